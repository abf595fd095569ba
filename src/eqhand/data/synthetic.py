"""The synthetic sample generator: one sample from ``(seed, split, index, config)``, deterministically.

A sample is drawn in two steps:

1. an **upright scene** from a random stream seeded by ``(seed, family, index)`` (``family`` is
   0 for ``train`` and 1 for ``val`` and all its rotated copies): hand shape, pose and 3D
   orientation (:mod:`eqhand.hand`), skin tone, lights and background (:mod:`eqhand.render`),
   the hand's distance (so that its bounding sphere fills ``fill_range`` of the half image) and
   a small offset from the optical axis (at most ``max_offset`` of the half image, in any
   direction, so the hand stays in view under any in-plane rotation);
2. an **in-plane rotation** ``theta ~ U(-r, r)`` (``r = config.rotation_range_deg``) about the
   optical axis, applied to the whole scene (:meth:`eqhand.render.Scene.rotated`).

The record (:func:`generate_sample`) holds numpy arrays with the keys of docs/CONVENTIONS.md:
``image (H, W, 3) uint8`` (the canonical pixels; the Dataset turns them into float32 ``(3, H, W)``
in [0, 1]), ``mask (H, W) bool``, ``vertices``/``vertices_cam (954, 3) float32`` (mm),
``joints3d (21, 3)``, ``joints2d (21, 2)``, ``K (3, 3)``, ``root (3,)`` (float32),
``rotation_deg`` (total in-plane rotation), ``index`` (the hand's index), plus
``extra_rotation_deg`` (the rotation added on top of the upright range, 0 for train/val) and
``is_left`` (bool). With ``config.left_fraction > 0`` that share of the hands are **left** hands:
the upright scene mirrored ``x -> -x`` with the winding reversed (:func:`mirror_upright`),
decided by a separate random stream (:func:`hand_is_left`) so that nothing else changes.

:func:`rotate_record` turns a record by a multiple of 90 degrees exactly (``np.rot90`` of the
pixels, an exact permutation with sign changes of the coordinates), which is how the
``val_rot90/180/270`` copies are made; :func:`generate_val_family` renders a validation hand at
``theta`` and ``theta + 45`` and derives all eight 45-degree multiples from those two renders.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..hand import HandShape, articulate, sample_orientation, sample_pose, sample_shape, template
from ..hand.pose import HandPose
from ..render import (
    BACKGROUND_KINDS, PinholeCamera, Scene, block_mean, render, rotate_pixels, rotate_points, sample_background,
    sample_lighting, sample_skin_tone, skin_albedo,
)
from ..render.backgrounds import ALL_KINDS
from ..render.forearm import forearm_albedo, forearm_mesh
from ..render.optical_axis import quarter_turns
from ..render.shading import Lighting
from .world import REALCROPS_BACKGROUNDS, WORLDS, WorldDraw, apply_sensor, draw_world
from ..errors import UsageError

GENERATOR_VERSION = "1.0.0"
"""Bumped whenever the same (seed, config) would give different bytes."""

FAMILIES = {"train": 0, "val": 1}
RECORD_KEYS = ("image", "mask", "vertices", "vertices_cam", "joints3d", "joints2d", "K", "root",
               "rotation_deg", "index", "extra_rotation_deg", "is_left")


@dataclass(frozen=True)
class SynthConfig:
    """Generator settings (all of them go into the dataset manifest)."""

    size: int = 256
    rotation_range_deg: float = 30.0
    fov_deg: float = 37.0
    fill_range: tuple[float, float] = (0.78, 0.95)
    max_offset: float = 0.04
    supersample: int = 1
    background_kinds: tuple[str, ...] = BACKGROUND_KINDS
    n_vertices: int = 954
    left_fraction: float = 0.0
    world: str = "default"

    def __post_init__(self) -> None:
        if int(self.size) != self.size or self.size < 8:
            raise UsageError(f"SynthConfig.size must be an integer >= 8 pixels, got {self.size}")
        if not 0.0 <= self.rotation_range_deg <= 180.0:
            raise UsageError(f"SynthConfig.rotation_range_deg must be in [0, 180], got {self.rotation_range_deg}")
        lo, hi = self.fill_range
        if not 0.1 <= lo <= hi <= 1.2:
            raise UsageError(f"SynthConfig.fill_range must satisfy 0.1 <= lo <= hi <= 1.2, got {self.fill_range}")
        if not 0.0 <= self.max_offset <= 0.3:
            raise UsageError(f"SynthConfig.max_offset must be in [0, 0.3], got {self.max_offset}")
        if not 0.0 <= self.left_fraction <= 1.0:
            raise UsageError(f"SynthConfig.left_fraction must be in [0, 1] (the share of left hands), got {self.left_fraction}")
        for k in self.background_kinds:
            if k not in ALL_KINDS:
                raise UsageError(f"unknown background kind {k!r}: expected a subset of {ALL_KINDS}")
        if self.world not in WORLDS:
            raise UsageError(f"SynthConfig.world must be one of {WORLDS}, got {self.world!r}")
        object.__setattr__(self, "fill_range", (float(lo), float(hi)))
        object.__setattr__(self, "background_kinds", tuple(self.background_kinds))

    def camera(self) -> PinholeCamera:
        return PinholeCamera.from_fov(self.size, self.fov_deg)

    @classmethod
    def named(cls, world: str, **overrides) -> "SynthConfig":
        """The settings of a named world (:mod:`eqhand.data.world`): ``default`` or ``realcrops``
        (which also makes half of the hands left hands and draws ``clutter`` backgrounds)."""
        base = {"default": {}, "realcrops": {"world": "realcrops", "left_fraction": 0.5,
                                             "background_kinds": REALCROPS_BACKGROUNDS}}
        if world not in base:
            raise UsageError(f"unknown synthetic world {world!r}: expected one of {WORLDS}")
        return cls(**{**base[world], **overrides})

    def to_dict(self) -> dict:
        d = asdict(self)
        d["fill_range"] = list(self.fill_range)
        d["background_kinds"] = list(self.background_kinds)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SynthConfig":
        d = dict(d)
        d["fill_range"] = tuple(d["fill_range"])
        d["background_kinds"] = tuple(d["background_kinds"])
        return cls(**d)


@dataclass(frozen=True)
class UprightScene:
    """Everything about a sample except its in-plane rotation."""

    shape: HandShape
    pose: HandPose
    orientation: np.ndarray
    scene: Scene
    root: np.ndarray  # (3,) float64, camera frame
    joints_cam: np.ndarray  # (21, 3) float64
    is_left: bool = False
    camera: PinholeCamera | None = None  # per-hand camera of the world (None: config.camera())
    draw: WorldDraw | None = None


def sample_rng(seed: int, split: str, index: int) -> np.random.Generator:
    """The random stream of one hand: seeded by ``(seed, family(split), index)``."""
    family = _family(split)
    if int(seed) < 0 or int(index) < 0:
        raise UsageError(f"seed and index must be non-negative integers, got seed={seed}, index={index}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), family, int(index)]))


def hand_is_left(seed: int, split: str, index: int, left_fraction: float) -> bool:
    """Whether hand ``index`` is a left hand: its own stream ``SeedSequence([seed, family, index, 1])``.

    A separate stream, so that the rest of the hand (and, with ``left_fraction = 0``, every byte of
    the dataset) is the same as without handedness.
    """
    if left_fraction <= 0.0:
        return False
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _family(split), int(index), 1]))
    return bool(rng.uniform() < left_fraction)


def mirror_upright(up: UprightScene) -> UprightScene:
    """The left hand mirrored from ``up``: the whole scene ``x -> -x`` (mesh winding reversed).

    docs/CONVENTIONS.md's camera with the principal point at the centre makes its image the
    flipped image of ``up`` (to rounding; :meth:`eqhand.render.Scene.mirrored`).
    """
    m = np.array([-1.0, 1.0, 1.0])  # eqhand.hand.handedness.MIRROR's diagonal
    return UprightScene(up.shape, up.pose, up.orientation, up.scene.mirrored(), up.root * m, up.joints_cam * m,
                        not up.is_left, up.camera, up.draw)


def _family(split: str) -> int:
    base = "val" if split.startswith("val") else split
    if base not in FAMILIES:
        raise UsageError(f"unknown split {split!r}: expected 'train', 'val' or 'val_rot*'")
    return FAMILIES[base]


def upright_scene(rng: np.random.Generator, config: SynthConfig, draw: WorldDraw | None = None) -> UprightScene:
    """Draw the upright scene of one hand (step 1 of the module docstring); ``draw``: the world's extras."""
    tpl = template(config.n_vertices)
    shape = sample_shape(rng)
    if draw is not None:
        shape = replace(shape, palm_length=draw.palm_length)
    pose = sample_pose(rng)
    orientation = sample_orientation(rng)
    verts, joints = articulate(pose, shape, tpl)
    verts = verts @ orientation.T
    joints = joints @ orientation.T
    centre = 0.5 * (verts.max(axis=0) + verts.min(axis=0))
    radius = float(np.linalg.norm(verts - centre, axis=1).max())
    cam = config.camera() if draw is None else PinholeCamera(config.size, draw.focal_256 * config.size / 256.0)
    fill = rng.uniform(*config.fill_range)
    depth = cam.focal * radius / (fill * config.size / 2.0)
    r_off = config.max_offset * np.sqrt(rng.uniform()) * depth * (config.size / 2.0) / cam.focal
    phi = rng.uniform(0, 2 * np.pi)
    target = np.array([r_off * np.cos(phi), r_off * np.sin(phi), depth])
    shift = target - centre
    tone = sample_skin_tone(rng)
    lighting = sample_lighting(rng)
    background = sample_background(rng, config.background_kinds)
    albedo = skin_albedo(tpl.regions, tone)
    faces = tpl.faces
    if draw is not None:
        tone = np.clip(tone * np.array(draw.tone_scale), 0.0, 1.0)
        albedo = skin_albedo(tpl.regions, tone)
        lighting = Lighting(min(1.0, lighting.ambient * draw.ambient_scale), lighting.directions,
                            lighting.intensities * np.array([draw.key_scale, 1.0]), lighting.colours)
        if draw.forearm:
            s = shape.scale
            fv, ff = forearm_mesh(rx=27.0 * s * shape.palm_width, rz=19.0 * s * shape.palm_thickness)
            fa = forearm_albedo(fv, tone, np.array(draw.sleeve_colour), draw.sleeve_from_mm)
            verts = np.concatenate([verts, fv @ orientation.T])
            faces = np.concatenate([faces, ff + len(albedo)])
            albedo = np.concatenate([albedo, fa])
    scene = Scene(verts + shift, faces, albedo, lighting, background)
    return UprightScene(shape, pose, orientation, scene, shift.copy(), joints + shift, camera=cam, draw=draw)


def _record(scene: Scene, root: np.ndarray, joints_cam: np.ndarray, config: SynthConfig, index: int,
            rotation_deg: float, extra_deg: float, is_left: bool = False, up: UprightScene | None = None) -> dict:
    cam = up.camera if up is not None and up.camera is not None else config.camera()
    n_hand_faces = 2 * config.n_vertices - 4  # the template's faces come first (V - E + F = 2)
    extra = len(scene.faces) > n_hand_faces  # a forearm: the mask is the hand's visible part only
    out = render(scene, cam, supersample=config.supersample, keep_fragments=extra)
    image = apply_sensor(out.image, up.draw if up is not None else None)
    mask = out.mask
    if extra:
        hand = (out.fragments.face >= 0) & (out.fragments.face < n_hand_faces)
        mask = block_mean(hand.astype(np.float64), config.supersample) >= 0.5 if config.supersample > 1 else hand
    vc = scene.vertices[:config.n_vertices]  # the hand; a forearm, when drawn, follows it
    return {
        "image": image,
        "mask": mask.copy(),
        "vertices": (vc - root).astype(np.float32),
        "vertices_cam": vc.astype(np.float32),
        "joints3d": (joints_cam - root).astype(np.float32),
        "joints2d": cam.project(joints_cam).astype(np.float32),
        "K": cam.K.astype(np.float32),
        "root": root.astype(np.float32),
        "rotation_deg": float(rotation_deg),
        "index": int(index),
        "extra_rotation_deg": float(extra_deg),
        "is_left": bool(is_left),
    }


def _rotated_state(up: UprightScene, theta: float):
    return (up.scene.rotated(theta), rotate_points(up.root, theta), rotate_points(up.joints_cam, theta))


def _state(seed: int, split: str, index: int, config: SynthConfig):
    rng = sample_rng(seed, split, index)
    up = upright_scene(rng, config, draw_world(config.world, seed, _family(split), index))
    if hand_is_left(seed, split, index, config.left_fraction):
        up = mirror_upright(up)
    r = config.rotation_range_deg
    theta = float(rng.uniform(-r, r)) if r > 0 else 0.0
    return up, theta


def generate_sample(seed: int, index: int, config: SynthConfig | None = None, split: str = "train",
                    extra_rotation_deg: float = 0.0) -> dict:
    """One record (module docstring) of ``split`` (``train`` or ``val``), rendered.

    ``extra_rotation_deg`` turns the scene further about the optical axis (on top of the sampled
    upright rotation). The same arguments always give the same arrays.
    """
    config = config or SynthConfig()
    up, theta = _state(seed, split, index, config)
    scene, root, joints = _rotated_state(up, theta)
    if extra_rotation_deg:
        e = float(extra_rotation_deg)
        scene, root, joints = scene.rotated(e), rotate_points(root, e), rotate_points(joints, e)
    return _record(scene, root, joints, config, index, theta + extra_rotation_deg, extra_rotation_deg, up.is_left, up)


def rotate_record(record: dict, quarter: int) -> dict:
    """The record turned CCW on screen by ``90 * quarter`` degrees, exactly (module docstring)."""
    k = int(quarter) % 4
    deg = 90.0 * k
    size = record["image"].shape[:2]
    out = dict(record)
    out["image"] = np.ascontiguousarray(np.rot90(record["image"], k, axes=(0, 1)))
    out["mask"] = np.ascontiguousarray(np.rot90(record["mask"], k, axes=(0, 1)))
    for key in ("vertices", "vertices_cam", "joints3d", "root"):
        out[key] = rotate_points(record[key], deg)
    out["joints2d"] = rotate_pixels(record["joints2d"].astype(np.float64), deg, size).astype(np.float32)
    out["rotation_deg"] = float(record["rotation_deg"]) + deg
    out["extra_rotation_deg"] = float(record["extra_rotation_deg"]) + deg
    return out


VAL_SPLITS = ("val", "val_rot90", "val_rot180", "val_rot270", "val_rot45")


def generate_val_family(seed: int, index: int, config: SynthConfig | None = None) -> dict[str, list[dict]]:
    """All validation records of one hand: ``{split: [records]}`` for :data:`VAL_SPLITS`.

    ``val``: the hand at its upright rotation ``theta``; ``val_rot90/180/270``: that record turned
    exactly; ``val_rot45``: eight records at ``theta + 45 k``, ``k = 0..7`` (even ``k`` are the
    exact turns of ``val``, odd ``k`` the exact turns of one render at ``theta + 45``).
    """
    config = config or SynthConfig()
    up, theta = _state(seed, "val", index, config)
    scene, root, joints = _rotated_state(up, theta)
    base = _record(scene, root, joints, config, index, theta, 0.0, up.is_left, up)
    turned = [base] + [rotate_record(base, k) for k in (1, 2, 3)]
    odd = _record(scene.rotated(45.0), rotate_points(root, 45.0), rotate_points(joints, 45.0), config, index,
                  theta + 45.0, 45.0, up.is_left, up)
    odd_turned = [odd] + [rotate_record(odd, k) for k in (1, 2, 3)]
    rot45 = [turned[k // 2] if k % 2 == 0 else odd_turned[k // 2] for k in range(8)]
    return {"val": [base], "val_rot90": [turned[1]], "val_rot180": [turned[2]], "val_rot270": [turned[3]],
            "val_rot45": rot45}


def generate_records(n: int, seed: int = 0, config: SynthConfig | None = None, split: str = "train",
                     extra_rotation_deg: float = 0.0) -> list[dict]:
    """``n`` records of a split, in memory (for tests and small experiments)."""
    return [generate_sample(seed, i, config, split, extra_rotation_deg) for i in range(int(n))]


def is_exact_rotation(deg: float) -> bool:
    """True when an in-plane rotation by ``deg`` acts exactly on the pixel grid."""
    return quarter_turns(deg) is not None


__all__ = [
    "GENERATOR_VERSION", "RECORD_KEYS", "SynthConfig", "UprightScene", "VAL_SPLITS", "generate_records",
    "generate_sample", "generate_val_family", "hand_is_left", "is_exact_rotation", "mirror_upright", "rotate_record",
    "sample_rng", "upright_scene",
]
