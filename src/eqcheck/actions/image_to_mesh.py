"""The end-to-end image-to-mesh law: :class:`ImageToMesh`.

An RGB image turned counter-clockwise on screen by ``theta`` shows the hand turned by
``Rz(-theta)`` in camera coordinates (x right, y down, z forward; docs/CONVENTIONS.md). A hand-mesh
model ``f: image -> vertices (B, V, 3)`` is equivariant when

.. math::  f(\\mathrm{rot}_{ccw}(x, \\theta)) = f(x)\\, R_z(-\\theta)^\\top .

``ImageToMesh(group)`` is the pair ``(ImageRotation(group, ...), PointsRotation(group,
frame="camera"))`` acting on ``(image, points)``; use ``.image`` as a model's input action and
``.points`` as its output action. It is exact for ``g`` iff the image part is (multiples of 90
degrees).

>>> from eqcheck.groups import C
>>> law = ImageToMesh(C(8))
>>> law.image.name, law.points.name
('ImageRotation(C8, bilinear)', 'PointsRotation(C8, camera frame)')
"""

from __future__ import annotations

from eqcheck.actions.image import ImageRotation
from eqcheck.actions.pair import Pair
from eqcheck.actions.points import PointsRotation
from eqcheck.groups import Group

__all__ = ["ImageToMesh"]


class ImageToMesh(Pair):
    """``(image, points) -> (rot_ccw(image, theta), points @ Rz(-theta).T)``.

    **Arguments:** ``group`` (``C(N)`` or ``SO2()``); ``interpolation`` and ``mask`` as in
    :class:`~eqcheck.actions.image.ImageRotation`.
    """

    def __init__(self, group: Group, interpolation: str = "bilinear", mask: str | None = None):
        self.image = ImageRotation(group, interpolation=interpolation, mask=mask)
        self.points = PointsRotation(group, frame="camera")
        super().__init__(self.image, self.points)
        self.name = f"ImageToMesh({group.name})"
