r"""The paper's training loss: vertex loss (Eq. 1) plus Laplacian loss (Eq. 2).

For a predicted mesh :math:`\hat v` and the true mesh :math:`v`, both ``(B, N, 3)`` (N = 954),

.. math::

    \mathcal{L}_v = \frac{1}{N} \sum_{i=1}^{N} \lVert v_i - \hat v_i \rVert_2^2, \qquad
    \mathcal{L}_l = \frac{1}{N} \sum_{i=1}^{N}
        \Big\lVert \delta_i - \frac{1}{B_i} \sum_{k \in \mathcal{N}(i)} \delta_k \Big\rVert_2^2,

with the offsets :math:`\delta_i = v_i - \hat v_i`, the neighbour set :math:`\mathcal{N}(i)` of
vertex ``i`` on the template mesh and :math:`B_i = |\mathcal{N}(i)|`. Both are averaged over the
batch. The total is :math:`\lambda_v \mathcal{L}_v + \lambda_l \mathcal{L}_l` with the paper's
:math:`\lambda_v = 1, \lambda_l = 10`.

Eq. 1 sums the squared error over x, y, z and averages over vertices; ``torch.nn.MSELoss`` (the
authors' public code) also averages over the three coordinates, which is Eq. 1 divided by 3.

Both losses are invariant under a rotation ``R`` applied to prediction and truth together
(``L(v R^T, v_hat R^T) == L(v, v_hat)``): the Laplacian ``L = I - D^{-1} A`` acts on the vertex
axis and ``R`` on the coordinate axis, so they commute, and the squared norm is rotation-invariant.

The losses take coordinates in whatever unit they are given; :class:`MeshLoss` divides both meshes
by ``unit_mm`` first (``unit_mm=1`` gives mm^2, ``unit_mm=1000`` gives m^2).

**Data with joints and no meshes** (:class:`HandLoss`). For a sample with true joints ``j (21, 3)``
and no mesh, the vertex loss is replaced by the joint loss through the regressor ``W (21, N)``
(:mod:`eqhand.hand.joints`) and the Laplacian term is taken against the template:

.. math::

    \mathcal{L}_j = \frac{1}{21} \sum_k \lVert (W \hat v)_k - j_k \rVert^2, \qquad
    \mathcal{L}_t = \frac{1}{N} \sum_i \lVert (L (\hat v - T R^\top))_i \rVert^2,

with ``T`` the template's rest mesh and ``R`` the rotation that best aligns it to the prediction
(Kabsch, not differentiated), so that ``L_t`` keeps the predicted surface locally shaped like the
template whatever its orientation. Both are invariant under a rotation of prediction and truth
together (``L_t`` because ``R`` turns with the prediction). Mesh samples of the same batch keep
Eq. 1 + Eq. 2; a batch of mesh samples only gives exactly :class:`MeshLoss`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import torch
from torch import nn
from eqhand.errors import UsageError

__all__ = [
    "vertex_loss",
    "laplacian_matrix",
    "neighbours_from_faces",
    "laplacian_loss",
    "MeshLoss",
    "HandLoss",
    "joint_loss",
    "template_laplacian_loss",
    "LAMBDA_V",
    "LAMBDA_L",
]

#: The paper's weights (section 3.7).
LAMBDA_V = 1.0
LAMBDA_L = 10.0


def _check_meshes(pred: torch.Tensor, target: torch.Tensor, what: str) -> None:
    if not isinstance(pred, torch.Tensor) or not isinstance(target, torch.Tensor):
        raise TypeError(
            f"{what}: expected torch tensors of shape (B, N, 3), got "
            f"{type(pred).__name__} and {type(target).__name__}"
        )
    if pred.shape != target.shape:
        raise ValueError(
            f"{what}: prediction and target must have the same shape (B, N, 3); got "
            f"{tuple(pred.shape)} and {tuple(target.shape)}"
        )
    if pred.ndim != 3 or pred.shape[-1] != 3:
        raise ValueError(
            f"{what}: expected meshes of shape (B, N, 3) (batch, vertices, xyz), got "
            f"{tuple(pred.shape)}; add a batch axis with x.unsqueeze(0) for a single mesh"
        )


def vertex_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Eq. 1: mean over vertices of the squared Euclidean vertex error, averaged over the batch.

    ``pred``, ``target``: ``(B, N, 3)``. Returns a scalar tensor.
    """
    _check_meshes(pred, target, "vertex_loss")
    return (target - pred).pow(2).sum(-1).mean()


def neighbours_from_faces(faces: torch.Tensor | Sequence[Sequence[int]], num_vertices: int) -> list[list[int]]:
    """The one-ring neighbour sets of a triangle mesh: vertex ``i``'s neighbours share an edge with it.

    ``faces``: ``(F, 3)`` integer vertex indices. Returns ``num_vertices`` sorted lists.
    """
    f = torch.as_tensor(faces, dtype=torch.int64)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"neighbours_from_faces: expected faces of shape (F, 3), got {tuple(f.shape)}")
    if f.numel() and (int(f.min()) < 0 or int(f.max()) >= num_vertices):
        raise ValueError(
            f"neighbours_from_faces: face indices must lie in [0, {num_vertices}), found "
            f"[{int(f.min())}, {int(f.max())}]"
        )
    sets: list[set[int]] = [set() for _ in range(num_vertices)]
    for a, b, c in f.tolist():
        sets[a].update((b, c))
        sets[b].update((a, c))
        sets[c].update((a, b))
    return [sorted(s) for s in sets]


def _neighbour_lists(neighbours: object, num_vertices: int | None) -> list[list[int]]:
    if isinstance(neighbours, torch.Tensor) and neighbours.ndim == 2 and neighbours.shape[0] == neighbours.shape[1] and (
        num_vertices is None or neighbours.shape[0] == num_vertices
    ) and neighbours.dtype in (torch.bool, torch.float32, torch.float64, torch.int64, torch.int32, torch.uint8):
        adj = neighbours.to(torch.bool)
        return [torch.nonzero(row).flatten().tolist() for row in adj]
    if isinstance(neighbours, Mapping):
        n = num_vertices if num_vertices is not None else 1 + max(int(k) for k in neighbours)
        return [sorted(int(j) for j in neighbours.get(i, ())) for i in range(n)]
    if isinstance(neighbours, Iterable):
        return [sorted(int(j) for j in row) for row in neighbours]
    raise TypeError(
        "laplacian_matrix: neighbours must be a list of neighbour-index lists (one per vertex), a "
        f"mapping vertex -> neighbours, or an (N, N) adjacency matrix; got {type(neighbours).__name__}"
    )


def laplacian_matrix(neighbours: object, num_vertices: int | None = None, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """The uniform mesh Laplacian ``L = I - D^{-1} A`` as a dense ``(N, N)`` tensor.

    ``(L @ delta)_i = delta_i - (1 / B_i) * sum_{k in N(i)} delta_k``, the vector inside Eq. 2's norm.
    A vertex without neighbours gets the row of the identity (its term is ``delta_i`` itself).

    ``neighbours``: one neighbour-index list per vertex (e.g. ``eqhand.hand.template.neighbours()``),
    a mapping vertex -> neighbours, or an ``(N, N)`` adjacency matrix.
    """
    rows = _neighbour_lists(neighbours, num_vertices)
    n = len(rows) if num_vertices is None else num_vertices
    if len(rows) != n:
        raise ValueError(
            f"laplacian_matrix: expected neighbour sets for {n} vertices, got {len(rows)}; pass the "
            f"template's neighbours() for the same mesh as the vertices"
        )
    lap = torch.eye(n, dtype=torch.float64)
    for i, row in enumerate(rows):
        nb = [j for j in row if j != i]
        if any(j < 0 or j >= n for j in nb):
            raise ValueError(f"laplacian_matrix: vertex {i} has a neighbour index outside [0, {n}): {nb}")
        if nb:
            lap[i, nb] -= 1.0 / len(nb)
    return lap.to(dtype)


def laplacian_loss(pred: torch.Tensor, target: torch.Tensor, laplacian: torch.Tensor) -> torch.Tensor:
    """Eq. 2 on the offsets ``delta = target - pred``; ``laplacian`` from :func:`laplacian_matrix`.

    ``pred``, ``target``: ``(B, N, 3)``; ``laplacian``: ``(N, N)``. Returns a scalar tensor.
    """
    _check_meshes(pred, target, "laplacian_loss")
    n = pred.shape[1]
    if laplacian.shape != (n, n):
        raise ValueError(
            f"laplacian_loss: the Laplacian is {tuple(laplacian.shape)} but the meshes have {n} "
            f"vertices; build it from the neighbour sets of the same {n}-vertex template"
        )
    delta = target - pred
    lap_delta = torch.matmul(laplacian.to(dtype=delta.dtype, device=delta.device), delta)
    return lap_delta.pow(2).sum(-1).mean()


class MeshLoss(nn.Module):
    r"""``lambda_v * L_v + lambda_l * L_l`` (Eq. 1 + Eq. 2) on ``(B, N, 3)`` meshes.

    ``forward(pred, target, laplacian_weight=None)`` returns a dict of scalar tensors ``total``,
    ``vertex`` and ``laplacian`` (the latter two unweighted). ``laplacian_weight`` overrides
    ``lambda_l`` for one call (0 during the authors' 50-epoch warm-up). Coordinates are divided by
    ``unit_mm`` first: with meshes in mm, ``unit_mm=1000`` reports the losses in m^2.
    """

    def __init__(self, neighbours: object, num_vertices: int | None = None, lambda_v: float = LAMBDA_V,
                 lambda_l: float = LAMBDA_L, unit_mm: float = 1.0) -> None:
        super().__init__()
        if unit_mm <= 0:
            raise UsageError(f"MeshLoss: unit_mm must be > 0 (mm per loss unit), got {unit_mm}")
        self.lambda_v = float(lambda_v)
        self.lambda_l = float(lambda_l)
        self.unit_mm = float(unit_mm)
        self.register_buffer("laplacian", laplacian_matrix(neighbours, num_vertices), persistent=False)

    def forward(self, pred: torch.Tensor, target: torch.Tensor,
                laplacian_weight: float | None = None) -> dict[str, torch.Tensor]:
        _check_meshes(pred, target, "MeshLoss")
        if self.unit_mm != 1.0:
            pred, target = pred / self.unit_mm, target / self.unit_mm
        lv = vertex_loss(pred, target)
        ll = laplacian_loss(pred, target, self.laplacian)
        wl = self.lambda_l if laplacian_weight is None else float(laplacian_weight)
        return {"total": self.lambda_v * lv + wl * ll, "vertex": lv, "laplacian": ll}


def joint_loss(pred: torch.Tensor, joints: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``L_j`` (module docstring): mean squared joint error of ``W pred`` against ``joints (B, 21, 3)``."""
    _check_meshes(pred, pred, "joint_loss")
    if weights.shape != (joints.shape[-2], pred.shape[1]):
        raise ValueError(f"joint_loss: the regressor is {tuple(weights.shape)} but the meshes have {pred.shape[1]} "
                         f"vertices and the joints {joints.shape[-2]} rows; use eqhand.hand.joints.default_regressor()")
    regressed = torch.matmul(weights.to(dtype=pred.dtype, device=pred.device), pred)
    return (regressed - joints.to(pred.dtype)).pow(2).sum(-1).mean()


def _kabsch(source: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Rotations ``(B, 3, 3)`` (det +1) minimising ``|| (source - mean) R^T - (target - mean) ||``."""
    x = source - source.mean(-2, keepdim=True)
    y = target - target.mean(-2, keepdim=True)
    u, _, vh = torch.linalg.svd(y.transpose(-1, -2) @ x)
    d = torch.sign(torch.linalg.det(u @ vh))
    d = torch.where(d == 0, torch.ones_like(d), d)
    diag = torch.ones(u.shape[:-1], dtype=u.dtype, device=u.device)
    diag[..., -1] = d
    return u @ torch.diag_embed(diag) @ vh


def template_laplacian_loss(pred: torch.Tensor, template_vertices: torch.Tensor, laplacian: torch.Tensor) -> torch.Tensor:
    """``L_t`` (module docstring): Eq. 2 on ``pred - T R^T`` with ``R`` aligning the template to ``pred``."""
    t = template_vertices.to(dtype=pred.dtype, device=pred.device).expand_as(pred)
    with torch.no_grad():
        r = _kabsch(t.double(), pred.detach().double()).to(pred.dtype)
    return laplacian_loss(pred, t @ r.transpose(-1, -2), laplacian)


class HandLoss(MeshLoss):
    r""":class:`MeshLoss` for mesh samples, ``lambda_j L_j + lambda_l L_t`` for joints-only samples.

    ``forward(pred, target, joints=None, has_mesh=None, laplacian_weight=None)``: ``has_mesh (B,)``
    bool (None: all samples have meshes, which is exactly :class:`MeshLoss`); ``joints (B, 21, 3)``
    the true joints (needed for samples without a mesh). Returns ``total`` (the per-sample losses
    averaged over the batch), ``vertex`` (mesh samples, unweighted), ``laplacian`` (Eq. 2 on mesh
    samples and ``L_t`` on joints-only ones, averaged over the batch, unweighted), ``joint`` and
    ``template_laplacian`` (joints-only samples, unweighted; 0 when there are none).
    """

    def __init__(self, neighbours: object, joint_weights, template_vertices, num_vertices: int | None = None,
                 lambda_v: float = LAMBDA_V, lambda_l: float = LAMBDA_L, lambda_j: float = 1.0,
                 unit_mm: float = 1.0) -> None:
        super().__init__(neighbours, num_vertices, lambda_v, lambda_l, unit_mm)
        self.lambda_j = float(lambda_j)
        self.register_buffer("joint_weights", torch.as_tensor(joint_weights, dtype=torch.float32), persistent=False)
        self.register_buffer("template_vertices", torch.as_tensor(template_vertices, dtype=torch.float32),
                             persistent=False)

    def forward(self, pred: torch.Tensor, target: torch.Tensor, joints: torch.Tensor | None = None,
                has_mesh: torch.Tensor | None = None, laplacian_weight: float | None = None) -> dict[str, torch.Tensor]:
        if has_mesh is None or bool(has_mesh.all()):
            out = super().forward(pred, target, laplacian_weight)
            zero = out["total"].new_zeros(())
            return {**out, "joint": zero, "template_laplacian": zero}
        if joints is None:
            raise UsageError("HandLoss: the batch has samples without a mesh (has_mesh False) but no 'joints3d'; "
                             "joints-only data must carry the true joints (B, 21, 3)")
        has_mesh = has_mesh.to(device=pred.device, dtype=torch.bool)
        wl = self.lambda_l if laplacian_weight is None else float(laplacian_weight)
        b = pred.shape[0]
        zero = pred.new_zeros(())
        out = {"vertex": zero, "laplacian": zero}
        total = zero
        if bool(has_mesh.any()):
            mesh = super().forward(pred[has_mesh], target[has_mesh], laplacian_weight)
            out.update(vertex=mesh["vertex"], laplacian=mesh["laplacian"])
            total = total + mesh["total"] * (int(has_mesh.sum()) / b)
        only = ~has_mesh
        p = pred[only] / self.unit_mm
        lj = joint_loss(p, joints.to(pred.device)[only] / self.unit_mm, self.joint_weights)
        lt = template_laplacian_loss(p, self.template_vertices / self.unit_mm, self.laplacian)
        total = total + (self.lambda_j * lj + wl * lt) * (int(only.sum()) / b)
        # the Laplacian column of the training log: Eq. 2 on mesh samples, L_t on joints-only ones
        n_m = int(has_mesh.sum())
        out["laplacian"] = (out["laplacian"] * n_m + lt * (b - n_m)) / b
        return {**out, "total": total, "joint": lj, "template_laplacian": lt}
