r"""The vertex -> 21-joint regressor: ``J = W V``, ``W (21, N)`` sparse and non-negative, rows summing to 1.

For a mesh ``V (N, 3)`` the joints are ``J = W V`` (``(21, 3)``, the order of
:mod:`eqhand.hand.skeleton`), batched ``(B, N, 3) -> (B, 21, 3)``. Each row of ``W`` is a convex
combination of vertices (``w >= 0``, ``sum w = 1``), so the regressor commutes with every rigid
motion and scaling of the mesh: ``W (s V R^T + t) = s (W V) R^T + t``; in particular it maps
root-relative meshes to joints relative to the same root, and a mirrored mesh to mirrored joints.

:func:`fit_regressor` solves, joint by joint, the non-negative least squares problem
``min_{w >= 0} sum_samples || V^T w - j ||^2 + rho^2 (1^T w - 1)^2`` (``scipy.optimize.nnls``;
the heavily weighted last row enforces the unit sum); NNLS solutions are sparse by themselves
(at most one non-zero per equation, in practice a handful per joint). :func:`default_regressor`
fits it on procedural hands of :mod:`eqhand.hand` (the distribution of the synthetic set),
deterministically, cached per template. Its :attr:`JointRegressor.topology_hash` is the template's
(:func:`eqhand.hand.template.topology_hash`): a regressor is refused for a mesh of another topology.

**Other joint definitions.** Datasets place joints differently (Ge et al.'s knuckles sit closer to
the wrist than the procedural skeleton's). :func:`adapt_regressor` refits ``W`` on a dataset's own
training split, from meshes (ground truth, or a model's predictions when the data has no meshes)
and that dataset's joints, and reports the held-out residual.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from ..errors import UsageError

__all__ = ["JointRegressor", "adapt_regressor", "default_regressor", "fit_regressor", "regressor_for_checkpoint",
           "regressor_residual_mm", "FORMAT"]

FORMAT = "eqhand-joint-regressor/1"
_SUM_WEIGHT = 10.0


@dataclass(frozen=True)
class JointRegressor:
    """``weights (21, N)`` float64 (non-negative, rows sum to 1), the mesh topology's hash and its origin."""

    weights: np.ndarray
    topology_hash: str
    source: str = ""

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=np.float64)
        if w.ndim != 2 or w.shape[0] != 21:
            raise UsageError(f"JointRegressor: weights must be (21, N_vertices), got {w.shape}")
        if (w < 0).any() or not np.allclose(w.sum(1), 1.0, atol=1e-6):
            raise UsageError("JointRegressor: weights must be non-negative with rows summing to 1 "
                             f"(row sums {w.sum(1).min():.6g}..{w.sum(1).max():.6g}); refit with fit_regressor")
        object.__setattr__(self, "weights", w)

    @property
    def n_vertices(self) -> int:
        return int(self.weights.shape[1])

    @property
    def support(self) -> list[np.ndarray]:
        """The vertices each joint uses (non-zero weights)."""
        return [np.nonzero(row)[0] for row in self.weights]

    def check(self, topology_hash: str | None = None, n_vertices: int | None = None) -> None:
        """Raise when the mesh (its hash, or its vertex count) is not the one this regressor was fitted for."""
        if topology_hash is not None and topology_hash != self.topology_hash:
            raise UsageError(f"joint regressor fitted for topology {self.topology_hash[:12]}..., the mesh has "
                             f"{topology_hash[:12]}...: fit one for this template (eqhand.hand.joints.fit_regressor)")
        if n_vertices is not None and n_vertices != self.n_vertices:
            raise UsageError(f"joint regressor expects meshes of {self.n_vertices} vertices, got {n_vertices}")

    def __call__(self, vertices):
        """Joints ``(..., 21, 3)`` of meshes ``(..., N, 3)`` (numpy or torch, keeps the type and dtype)."""
        n = vertices.shape[-2]
        self.check(n_vertices=n)
        if isinstance(vertices, torch.Tensor):
            w = torch.as_tensor(self.weights, dtype=vertices.dtype, device=vertices.device)
            return torch.matmul(w, vertices)
        v = np.asarray(vertices)
        return np.matmul(self.weights, v.astype(np.float64)).astype(v.dtype if v.dtype.kind == "f" else np.float64)

    def to_dict(self) -> dict[str, Any]:
        """A JSON- and ``torch.load(weights_only=True)``-safe description (sparse: indices and values)."""
        rows = [np.nonzero(r)[0] for r in self.weights]
        return {"format": FORMAT, "topology_hash": self.topology_hash, "n_vertices": self.n_vertices,
                "source": self.source, "indices": [r.tolist() for r in rows],
                "values": [self.weights[j, r].tolist() for j, r in enumerate(rows)]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "JointRegressor":
        if d.get("format") != FORMAT:
            raise UsageError(f"not a joint regressor: format {d.get('format')!r}, expected {FORMAT!r}")
        w = np.zeros((21, int(d["n_vertices"])))
        for j, (idx, val) in enumerate(zip(d["indices"], d["values"])):
            w[j, np.asarray(idx, dtype=np.int64)] = val
        return cls(w, str(d["topology_hash"]), str(d.get("source", "")))


def _as_numpy(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def fit_regressor(vertices, joints, topology_hash: str, source: str = "", candidates: int = 48) -> JointRegressor:
    """NNLS fit (module docstring) of ``W`` on ``vertices (n, N, 3)`` and ``joints (n, 21, 3)`` (mm).

    Each joint may use only its ``candidates`` nearest vertices (by the mean distance over the
    samples), which keeps every problem small and the support local.
    """
    from scipy.optimize import nnls  # scipy: heavy import, only when fitting

    v, j = _as_numpy(vertices), _as_numpy(joints)
    if v.ndim != 3 or v.shape[-1] != 3 or j.shape != (v.shape[0], 21, 3):
        raise UsageError(f"fit_regressor: expected vertices (n, N, 3) and joints (n, 21, 3), got {v.shape} and {j.shape}")
    scale = float(np.abs(v).max()) or 1.0
    dist = np.linalg.norm(v[:, None, :, :] - j[:, :, None, :], axis=-1).mean(0)  # (21, N)
    w = np.zeros((21, v.shape[1]))
    for k in range(21):
        near = np.sort(np.argsort(dist[k])[:min(candidates, v.shape[1])])
        a = np.concatenate([v[:, near, :].transpose(0, 2, 1).reshape(-1, len(near)) / scale,
                            np.full((1, len(near)), _SUM_WEIGHT)])
        b = np.concatenate([j[:, k, :].reshape(-1) / scale, [_SUM_WEIGHT]])
        w[k, near], _ = nnls(a, b, maxiter=100 * len(near))
    w[w < 1e-9] = 0.0
    w /= w.sum(1, keepdims=True)
    return JointRegressor(w, topology_hash, source)


def regressor_residual_mm(reg: JointRegressor, vertices, joints) -> dict[str, float]:
    """Mean and max joint distance ``|| W v - j ||`` (mm) over samples and joints."""
    d = np.linalg.norm(reg(_as_numpy(vertices)) - _as_numpy(joints), axis=-1)
    return {"mean_mm": float(d.mean()), "max_mm": float(d.max()), "per_joint_mm": d.mean(0).tolist()}


def _procedural_hands(n: int, seed: int, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    from .articulate import articulate
    from .pose import sample_orientation, sample_pose
    from .shape import sample_shape
    from .template import template

    rng = np.random.default_rng(seed)
    tpl = template(n_vertices)
    vs, js = [], []
    for _ in range(n):
        v, j = articulate(sample_pose(rng), sample_shape(rng), tpl)
        r = sample_orientation(rng)
        vs.append(v @ r.T)
        js.append(j @ r.T)
    return np.stack(vs), np.stack(js)


@functools.lru_cache(maxsize=4)
def default_regressor(n_vertices: int = 954, n_hands: int = 120, seed: int = 0) -> JointRegressor:
    """The regressor of the procedural hand (module docstring), fitted on ``n_hands`` of its hands."""
    from .template import template

    v, j = _procedural_hands(n_hands, seed, n_vertices)
    return fit_regressor(v, j, template(n_vertices).topology_hash(),
                         source=f"procedural hands (eqhand.hand), n={n_hands}, seed={seed}")


def adapt_regressor(vertices, joints, topology_hash: str, holdout: float = 0.15,
                    source: str = "adapted") -> tuple[JointRegressor, dict[str, float]]:
    """Refit ``W`` on a dataset's meshes and its own joint definition; returns ``(regressor, residual)``.

    The last ``holdout`` share of the samples is held out: ``residual`` gives the held-out
    ``mean_mm`` / ``max_mm`` of the adapted regressor and ``default_mean_mm`` of
    :func:`default_regressor` on the same samples, so the effect of the definition is measured.
    """
    v, j = _as_numpy(vertices), _as_numpy(joints)
    n = len(v)
    n_fit = max(1, int(round(n * (1 - holdout)))) if n > 1 else n
    reg = fit_regressor(v[:n_fit], j[:n_fit], topology_hash, source=source)
    test_v, test_j = (v[n_fit:], j[n_fit:]) if n_fit < n else (v, j)
    out = regressor_residual_mm(reg, test_v, test_j)
    out["n_fit"], out["n_heldout"] = n_fit, len(test_v)
    try:
        out["default_mean_mm"] = regressor_residual_mm(default_regressor(v.shape[1]), test_v, test_j)["mean_mm"]
    except ValueError:  # no template of that size
        pass
    return reg, out


def regressor_for_checkpoint(checkpoint: Mapping[str, Any], n_vertices: int = 954) -> JointRegressor:
    """The regressor saved with a model (``extra["joint_regressor"]``), else :func:`default_regressor`.

    A regressor whose topology hash is not the checkpoint's is refused (``ValueError``).
    """
    saved = (checkpoint.get("extra") or {}).get("joint_regressor")
    reg = JointRegressor.from_dict(saved) if saved is not None else default_regressor(n_vertices)
    reg.check(topology_hash=checkpoint.get("topology_hash", reg.topology_hash), n_vertices=n_vertices)
    return reg
