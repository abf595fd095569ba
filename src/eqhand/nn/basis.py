r"""Equivariant bases between tensor powers, solved once with emlp and cached on disk.

For a group ``G`` with orthogonal defining representation ``V`` (``d = dim V``), the equivariant
linear maps ``W: V^{(x) a} -> V^{(x) b}`` are the solutions of

.. math::

    \rho_b(g)\, W\, \rho_a(g)^{\top} = W \quad \forall g \in G
    \iff d\rho_{a+b}(A)\,\mathrm{vec}(W) = 0 \ \ (A \in \mathfrak{g}),\quad
    (\rho_{a+b}(h) - I)\,\mathrm{vec}(W) = 0 \ \ (h \text{ discrete generators}),

with ``vec`` row-major over ``(out, in)`` (emlp's layout of ``rep_in >> rep_out``).
:func:`hom_basis` returns an orthonormal basis ``B`` of shape ``(k, d**b, d**a)``
(``sum_{i,j} B_k[i,j] B_l[i,j] = delta_kl``) and ``k`` equals emlp's
``(V**a >> V**b).equivariant_basis().shape[1]``. Examples: ``V -> V`` is 1-dimensional for SO(3)
(the identity) and 2-dimensional for SO(2) (identity and the 90-degree rotation).

How it is solved: emlp builds the constraint matrix (``Rep.constraint_matrix``). For SO(n), O(n)
and permutation groups its entries are small integers, exact in float32 and float64, so the null
space, computed here in float64 numpy, is the same whether jax's x64 mode is on (escnn switches it
on) or off. emlp's own ``equivariant_basis()`` is asked for its dimension as a cross-check. The
basis is made deterministic (the orthogonal projector onto the solution space, then a
column-pivoted QR with a sign convention), checked against the constraint in float64, and written
atomically to ``$EQHAND_CACHE/emlp-bases`` (default ``~/.cache/eqhand/emlp-bases``), one ``.npz``
file per ``(group, a, b)``, keyed by a hash of the group's generators and the two ranks. A cache
file that fails to load or to validate is re-solved with a :class:`BasisCacheWarning`.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
from emlp.reps import Scalar, V

from eqcheck.util.atomic import atomic_open

__all__ = [
    "BASIS_FORMAT",
    "BasisCacheWarning",
    "BasisError",
    "basis_cache_dir",
    "basis_key",
    "clear_memory_cache",
    "constraint_matrix64",
    "hom_basis",
    "invariant_basis",
]

#: Bumped whenever the stored array's meaning changes; part of every cache key.
BASIS_FORMAT = 1
_TOL = 1e-9
_MEMORY: dict[str, np.ndarray] = {}


class BasisError(RuntimeError):
    """The equivariant basis could not be solved or does not satisfy its constraint."""


class BasisCacheWarning(UserWarning):
    """A cached basis file was unreadable or invalid and has been solved again."""


def basis_cache_dir() -> Path:
    """``$EQHAND_CACHE/emlp-bases``, or ``~/.cache/eqhand/emlp-bases`` when the variable is unset."""
    root = os.environ.get("EQHAND_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "eqhand")
    return Path(root) / "emlp-bases"


def clear_memory_cache() -> None:
    """Forget the bases held in this process (the disk cache is left alone)."""
    _MEMORY.clear()


def _generators64(group: Any) -> tuple[np.ndarray, np.ndarray]:
    d = int(group.d)
    lie = np.asarray(group.lie_algebra, dtype=np.float64).reshape(-1, d, d)
    disc = np.asarray(group.discrete_generators, dtype=np.float64).reshape(-1, d, d)
    return lie, disc


def _group_digest(group: Any) -> str:
    lie, disc = _generators64(group)
    h = hashlib.sha256()
    h.update(f"{type(group).__module__}.{type(group).__qualname__}|{group}|d={group.d}".encode())
    h.update(lie.tobytes())
    h.update(b"|")
    h.update(disc.tobytes())
    return h.hexdigest()


def basis_key(group: Any, rank_in: int, rank_out: int) -> str:
    """The JSON text that identifies ``hom_basis(group, rank_in, rank_out)`` in the cache."""
    return json.dumps(
        {
            "format": BASIS_FORMAT,
            "group": str(group),
            "group_sha256": _group_digest(group),
            "rep_in": f"V**{rank_in}",
            "rep_out": f"V**{rank_out}",
        },
        sort_keys=True,
    )


def _cache_path(group: Any, rank_in: int, rank_out: int) -> Path:
    key = basis_key(group, rank_in, rank_out)
    safe = "".join(ch if ch.isalnum() else "" for ch in str(group)) or "group"
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    return basis_cache_dir() / f"{safe}_T{rank_in}-T{rank_out}_{digest}.npz"


def _emlp_rep(group: Any, rank_in: int, rank_out: int) -> Any:
    def power(r: int) -> Any:
        return Scalar(group) if r == 0 else (V**r)(group)

    return power(rank_in) >> power(rank_out)


def constraint_matrix64(group: Any, rank: int) -> np.ndarray:
    """float64 ``(c, d**rank)`` constraint on ``V^{(x) rank}``, built here from the generators.

    ``dρ(A) = sum_i I (x) .. (x) A (x) .. (x) I`` and ``ρ(h) - I = h (x) .. (x) h - I``: an independent
    check of what emlp solved (it does not go through jax).
    """
    return _constraint64(_group_digest(group), group, rank)


@lru_cache(maxsize=64)
def _constraint64_cached(digest: str, rank: int, lie_bytes: bytes, disc_bytes: bytes, d: int) -> np.ndarray:
    lie = np.frombuffer(lie_bytes, dtype=np.float64).reshape(-1, d, d)
    disc = np.frombuffer(disc_bytes, dtype=np.float64).reshape(-1, d, d)
    n = d**rank
    rows = []
    eye = np.eye(d)
    for a in lie:
        total = np.zeros((n, n))
        for pos in range(rank):
            term = np.ones((1, 1))
            for i in range(rank):
                term = np.kron(term, a if i == pos else eye)
            total += term
        rows.append(total)
    for h in disc:
        term = np.ones((1, 1))
        for _ in range(rank):
            term = np.kron(term, h)
        rows.append(term - np.eye(n))
    return np.concatenate(rows, axis=0) if rows else np.zeros((1, n))


def _constraint64(digest: str, group: Any, rank: int) -> np.ndarray:
    lie, disc = _generators64(group)
    return _constraint64_cached(digest, rank, lie.tobytes(), disc.tobytes(), int(group.d))


def _canonical(q: np.ndarray) -> np.ndarray:
    """A deterministic orthonormal basis of span(q): pivoted QR of the projector, signs fixed."""
    k = q.shape[1]
    if k == 0:
        return q
    proj = q @ q.T
    qr, _, _ = scipy.linalg.qr(proj, pivoting=True, mode="economic")
    basis = qr[:, :k]
    for j in range(k):
        col = basis[:, j]
        lead = np.flatnonzero(np.abs(col) > np.abs(col).max() * (1 - 1e-9))[0]
        if col[lead] < 0:
            basis[:, j] = -col
    basis[np.abs(basis) < 1e-15] = 0.0
    return basis


def _solve(group: Any, rank_in: int, rank_out: int) -> np.ndarray:
    rep = _emlp_rep(group, rank_in, rank_out)
    n = int(group.d) ** (rank_in + rank_out)
    c = np.asarray(rep.constraint_matrix().to_dense(), dtype=np.float64).reshape(-1, n)
    if not np.all(np.isfinite(c)):
        raise BasisError(f"emlp's constraint matrix for {rep} over {group} has non-finite entries")
    _, s, vh = np.linalg.svd(c, full_matrices=True)
    rank = int((s > _TOL * max(1.0, float(s.max(initial=0.0)))).sum())
    q = vh[rank:].T.copy()
    k_emlp = int(rep.equivariant_basis().shape[-1])
    if q.shape[1] != k_emlp:
        raise BasisError(
            f"the float64 null space of emlp's constraint for V**{rank_in} -> V**{rank_out} over {group} "
            f"has dimension {q.shape[1]}, but emlp's equivariant_basis() has {k_emlp}; the group's "
            f"generators are probably not exact in float32. Use a group with integer generators "
            f"(SO(n), O(n), S(n), Z(n)) or enable jax x64 before building."
        )
    return _canonical(q).T.reshape(-1, int(group.d) ** rank_out, int(group.d) ** rank_in)


def _validate(basis: Any, group: Any, rank_in: int, rank_out: int) -> np.ndarray:
    d = int(group.d)
    shape = (d**rank_out, d**rank_in)
    b = np.asarray(basis)
    if b.dtype != np.float64 or b.ndim != 3 or b.shape[1:] != shape:
        raise BasisError(f"expected a float64 array of shape (k, {shape[0]}, {shape[1]}), found {b.dtype} {b.shape}")
    if not np.all(np.isfinite(b)):
        raise BasisError("the basis has non-finite entries")
    flat = b.reshape(b.shape[0], shape[0] * shape[1])
    gram_err = float(np.abs(flat @ flat.T - np.eye(flat.shape[0])).max(initial=0.0))
    if gram_err > 1e-10:
        raise BasisError(f"the basis is not orthonormal (max |B B^T - I| = {gram_err:.2e})")
    resid = float(np.abs(_constraint64(_group_digest(group), group, rank_in + rank_out) @ flat.T).max(initial=0.0))
    if resid > 1e-10:
        raise BasisError(f"the basis violates the equivariance constraint (max residual {resid:.2e})")
    return b


def _load(path: Path, key: str, group: Any, rank_in: int, rank_out: int) -> np.ndarray:
    with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
        if set(data.files) != {"basis", "key"}:
            raise BasisError(f"expected arrays 'basis' and 'key', found {sorted(data.files)}")
        stored_key = str(data["key"])
        if stored_key != key:
            raise BasisError(f"the file's key {stored_key!r} differs from the expected {key!r}")
        basis = np.array(data["basis"])
    return _validate(basis, group, rank_in, rank_out)


def _save(path: Path, key: str, basis: np.ndarray) -> None:
    with atomic_open(path, "wb", fsync=True) as fh:
        np.savez(fh, basis=basis, key=np.array(key))


def hom_basis(group: Any, rank_in: int, rank_out: int) -> np.ndarray:
    """Orthonormal basis of the G-equivariant maps ``V^{(x) rank_in} -> V^{(x) rank_out}``.

    Returns a read-only float64 array of shape ``(k, d**rank_out, d**rank_in)`` (``k`` may be 0).
    Solved with emlp on first use, then read from memory or from the disk cache.
    """
    for name, r in (("rank_in", rank_in), ("rank_out", rank_out)):
        if not (isinstance(r, (int, np.integer)) and r >= 0):
            raise ValueError(f"expected a non-negative int {name}, found {r!r}")
    key = basis_key(group, rank_in, rank_out)
    if key in _MEMORY:
        return _MEMORY[key]
    path = _cache_path(group, rank_in, rank_out)
    basis = None
    if path.exists():
        try:
            basis = _load(path, key, group, rank_in, rank_out)
        except Exception as err:  # corrupt, truncated, stale or tampered file: solve again
            warnings.warn(
                f"eqhand: the cached basis {path} could not be used ({type(err).__name__}: {err}); "
                f"solving it again with emlp and overwriting the file.",
                BasisCacheWarning,
                stacklevel=2,
            )
    if basis is None:
        basis = _validate(_solve(group, rank_in, rank_out), group, rank_in, rank_out)
        try:
            _save(path, key, basis)
        except OSError as err:
            warnings.warn(
                f"eqhand: could not write the basis cache {path} ({err}); set EQHAND_CACHE to a writable "
                f"folder to avoid solving again in every process.",
                BasisCacheWarning,
                stacklevel=2,
            )
    basis = np.ascontiguousarray(basis)
    basis.setflags(write=False)
    _MEMORY[key] = basis
    return basis


def invariant_basis(group: Any, rank: int) -> np.ndarray:
    """Orthonormal basis ``(k, d**rank)`` of the invariant vectors of ``V^{(x) rank}`` (bias space)."""
    return hom_basis(group, 0, rank)[:, :, 0]
