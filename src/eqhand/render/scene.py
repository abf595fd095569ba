"""A renderable scene (mesh, albedo, lights, background) and the renderer that draws it.

:func:`render` rasterises the mesh (:mod:`.rasterizer`), interpolates vertex normals and albedo,
shades them (:mod:`.shading`) and composites over the background (:mod:`.backgrounds`).
:meth:`Scene.rotated` rotates **everything** about the optical axis: vertices by ``Rz(-theta)``,
light directions likewise, the background with the image plane. The renderer satisfies

.. math:: \\mathrm{render}(\\mathrm{scene.rotated}(90 k)) = \\mathrm{rot90}(\\mathrm{render}(\\mathrm{scene}), k)

bit for bit for a centred camera with ``fx = fy`` (any size, odd or even), also with
``supersample > 1``: the ``s x s`` sub-pixel block of each pixel is averaged after sorting its
values, so the order of summation does not depend on the orientation.

Shapes: image ``(H, W, 3)`` float64 in [0, 1], mask ``(H, W)`` bool (pixel covered by the mesh;
with supersampling, at least half of its sub-pixels).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backgrounds import Background
from .camera import PinholeCamera
from .optical_axis import rotate_points
from .rasterizer import Fragments, rasterize
from .shading import Lighting, lambertian, normalise, vertex_normals
from ..errors import UsageError


@dataclass(frozen=True)
class Scene:
    """``vertices (V, 3)`` camera frame mm, ``faces (F, 3)``, ``albedo (V, 3)``, lights, background."""

    vertices: np.ndarray
    faces: np.ndarray
    albedo: np.ndarray
    lighting: Lighting
    background: Background

    def rotated(self, theta_deg: float) -> "Scene":
        """The scene turned about the optical axis so that its image rotates CCW by ``theta_deg``."""
        return Scene(
            rotate_points(self.vertices, theta_deg),
            self.faces,
            self.albedo,
            self.lighting.rotated(theta_deg),
            self.background.rotated(theta_deg),
        )

    def mirrored(self) -> "Scene":
        """The mirror image ``x -> -x`` of the whole scene (a left hand from a right one).

        Vertices and light directions are mirrored, the faces' winding reversed (outward normals
        stay outward), the background flipped. With a centred principal point the rendering is the
        original one flipped left-right, to rounding: ``render(scene.mirrored()) ~= fliplr(render(scene))``
        (tests/eqhand/render/test_render_mirror.py measures the difference).
        """
        v = np.array(self.vertices, dtype=np.float64, copy=True)
        v[:, 0] = -v[:, 0]
        faces = np.ascontiguousarray(np.asarray(self.faces)[:, [0, 2, 1]])
        return Scene(v, faces, self.albedo, self.lighting.mirrored(), self.background.mirrored())


@dataclass(frozen=True)
class Rendering:
    """``image (H, W, 3)`` float64 in [0, 1], ``mask (H, W)`` bool, optional fragments."""

    image: np.ndarray
    mask: np.ndarray
    fragments: Fragments | None

    def chw(self) -> np.ndarray:
        """The image as ``(3, H, W)`` float32 (the layout of the model's input)."""
        return np.ascontiguousarray(self.image.transpose(2, 0, 1), dtype=np.float32)


def block_mean(x: np.ndarray, factor: int) -> np.ndarray:
    """Mean over ``factor x factor`` blocks of the first two axes ``(H, W, ...)``, order-independent.

    The block's values are sorted before they are summed one by one, so the result depends only
    on the multiset of values in the block: block means commute exactly with 90-degree rotations.
    """
    if factor == 1:
        return np.asarray(x, dtype=np.float64)
    h, w = x.shape[:2]
    if h % factor or w % factor:
        raise ValueError(f"block_mean: size {h}x{w} is not divisible by the factor {factor}")
    rest = x.shape[2:]
    b = x.reshape(h // factor, factor, w // factor, factor, *rest)
    b = np.moveaxis(b, 2, 1).reshape(h // factor, w // factor, factor * factor, *rest)
    b = np.sort(b, axis=2)
    acc = b[:, :, 0].astype(np.float64)
    for i in range(1, factor * factor):
        acc = acc + b[:, :, i]
    return acc / float(factor * factor)


def _barycentric(attr: np.ndarray, tri: np.ndarray, b: np.ndarray) -> np.ndarray:
    return b[:, 0:1] * attr[tri[:, 0]] + b[:, 1:2] * attr[tri[:, 1]] + b[:, 2:3] * attr[tri[:, 2]]


def render(scene: Scene, camera: PinholeCamera, supersample: int = 1, keep_fragments: bool = False,
           cull_back: bool = True) -> Rendering:
    """Render a scene with a centred pinhole camera (see the module docstring).

    ``cull_back`` skips triangles facing away from the camera (right for the closed, outward-wound
    template; pass False for meshes of unknown winding).
    """
    if int(supersample) != supersample or supersample < 1:
        raise UsageError(f"supersample must be a positive integer, got {supersample}")
    cam = camera.upsampled(supersample) if supersample > 1 else camera
    frags = rasterize(scene.vertices, scene.faces, cam.K, cam.size, cull_back=cull_back)
    mask = frags.mask
    image = scene.background.render(cam.size, where=~mask)
    if mask.any():
        normals = vertex_normals(scene.vertices, scene.faces)
        tri = np.asarray(scene.faces)[frags.face[mask]]
        b = frags.bary[mask]
        n = normalise(_barycentric(normals, tri, b))
        albedo = _barycentric(np.asarray(scene.albedo, dtype=np.float64), tri, b)
        image[mask] = lambertian(n, albedo, scene.lighting)
    if supersample > 1:
        image = block_mean(image, supersample)
        cover = block_mean(mask.astype(np.float64), supersample)
        mask = cover >= 0.5
    return Rendering(image, mask, frags if keep_fragments else None)
