"""The renderer: pinhole camera, z-buffer rasteriser, Lambertian shading and backgrounds.

``render(scene.rotated(90 k), camera) == rot90(render(scene, camera), k)`` pixel for pixel
(docs/CONVENTIONS.md); see :mod:`eqhand.render.scene`.
"""

from .backgrounds import KINDS as BACKGROUND_KINDS
from .backgrounds import Background, sample_background
from .camera import PinholeCamera, downsample_intrinsics, downsample_pixels, intrinsics, project_with_K
from .optical_axis import quarter_turns, rotate_image, rotate_pixels, rotate_points, rz_deg
from .rasterizer import Fragments, rasterize
from .scene import Rendering, Scene, block_mean, render
from .shading import SKIN_TONES, Lighting, lambertian, sample_lighting, sample_skin_tone, skin_albedo, vertex_normals

__all__ = [
    "BACKGROUND_KINDS", "Background", "Fragments", "Lighting", "PinholeCamera", "Rendering", "SKIN_TONES",
    "Scene", "block_mean", "downsample_intrinsics", "downsample_pixels", "intrinsics", "lambertian",
    "project_with_K", "quarter_turns", "rasterize", "render", "rotate_image", "rotate_pixels",
    "rotate_points", "rz_deg", "sample_background", "sample_lighting", "sample_skin_tone", "skin_albedo",
    "vertex_normals",
]
