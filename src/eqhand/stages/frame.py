r"""The model's last step: points in the math frame -> millimetres in the camera frame.

Inside the model the SO(2)/SO(3) stages use the math frame (x right, y up, z toward the viewer);
meshes are given in the camera frame (x right, y down, z forward; docs/CONVENTIONS.md). The two
differ by the proper rotation ``P = diag(1, -1, -1)`` (``P = P^T = P^-1``):

.. math::

    v_\mathrm{cam} = s\, v_\mathrm{math} P, \qquad
    F(v\, R^\top) = F(v)\, (P R P)^\top \quad \text{for every } R \in SO(3),

with ``s`` the output scale (millimetres per model unit). For a rotation about the optical axis,
``P Rz(theta) P = Rz(-theta)``: the C_N element of angle theta, which acts by ``Rz(theta)`` in the
math frame, acts by ``Rz(-theta)`` on camera-frame points, the renderer's law.

Shapes: ``(..., n, 3) -> (..., n, 3)``. ``in_rep`` is eqcheck ``n * vector`` of SO(3) (math
frame); ``out_rep`` is the conjugated representation ``g -> I_n kron P R(g) P``.

Example::

    >>> f = CameraFrame(num_points=2, scale=100.0)
    >>> f(torch.tensor([[[1.0, 2.0, 3.0], [0.0, -1.0, 0.5]]]))
    tensor([[[ 100., -200., -300.],
             [   0.,  100.,  -50.]]])
"""

from __future__ import annotations

import functools

import torch

from eqcheck.groups import SO3
from eqcheck.representations import Representation, vector
from eqhand.sizes import EqHandConfig
from eqhand.errors import UsageError

__all__ = ["CameraFrame", "P"]

#: The math-to-camera change of frame, ``diag(1, -1, -1)`` (float64).
P = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64))


class CameraFrame(torch.nn.Module):
    """``v -> scale * v @ P``: math-frame model units to camera-frame millimetres (see module docstring).

    **Arguments:**

    - ``num_points``: points per sample (954 for the mesh); used for the declared representations
      and to validate the input.
    - ``scale``: millimetres per model unit (the network works in O(1) units; 100 mm by default in
      the model presets). A positive scalar commutes with every rotation.
    """

    def __init__(self, num_points: int = 954, scale: float = 1.0) -> None:
        super().__init__()
        if not isinstance(num_points, int) or num_points < 1:
            raise UsageError(f"`num_points` must be a positive int, got {num_points!r}")
        if not (isinstance(scale, (int, float)) and scale > 0):
            raise UsageError(f"`scale` must be a positive number (mm per model unit), got {scale!r}")
        self.num_points = num_points
        self.scale = float(scale)
        self.register_buffer("signs", torch.tensor([1.0, -1.0, -1.0]), persistent=False)

    @classmethod
    def from_config(cls, config: EqHandConfig) -> "CameraFrame":
        """The camera frame of :class:`eqhand.sizes.EqHandConfig` ``config``: its points and scale."""
        return cls(config.out_points, scale=config.output_scale_mm)

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        """``(..., num_points, 3)`` math frame -> ``(..., num_points, 3)`` camera frame, times ``scale``."""
        if not isinstance(v, torch.Tensor) or v.dim() < 2 or tuple(v.shape[-2:]) != (self.num_points, 3):
            shape = tuple(v.shape) if isinstance(v, torch.Tensor) else type(v).__name__
            raise ValueError(f"expected points (..., {self.num_points}, 3) in the math frame, got {shape}")
        return v * (self.signs.to(v.dtype) * self.scale)

    @functools.cached_property
    def in_rep(self) -> Representation:
        """eqcheck ``num_points * vector`` of SO(3): math-frame points ``(..., num_points, 3)``."""
        return self.num_points * vector(SO3())

    @functools.cached_property
    def out_rep(self) -> Representation:
        """eqcheck Representation of SO(3): ``g -> I_n kron (P R(g) P)`` (camera-frame points)."""
        n = self.num_points

        def matrix(g) -> torch.Tensor:
            r = g.matrix.to(torch.float64)
            return torch.kron(torch.eye(n, dtype=torch.float64), P @ r @ P)

        return Representation(SO3(), 3 * n, matrix, name=f"{n}*camera(V)")

    def extra_repr(self) -> str:
        return f"num_points={self.num_points}, scale={self.scale}, P=diag(1, -1, -1)"
