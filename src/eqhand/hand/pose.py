"""Hand poses (21 joint angles), their sampling distribution, and the global 3D orientation.

**Pose distribution** (:func:`sample_pose`, documented in docs/DATA.md). Six prototypes, in
degrees, per finger ``[MCP flexion, MCP spread, PIP, DIP]`` and for the thumb
``[CMC flexion, CMC abduction, MCP flexion, MCP abduction, IP]`` (see ``PROTOTYPES_DEG``):
``open``, ``relaxed``, ``fist``, ``pinch`` (thumb and index tips toward each other),
``pointing`` (index straight, others curled) and ``spread``. A draw picks a prototype (equal
probability); with probability 0.6 it blends it with a second one, ``(1 - t) A + t B``,
``t ~ U(0, 1)`` (the range in between); then every finger gets its own curl offset
``N(0, 10^2)`` on its flexion angles, every angle a jitter ``N(0, 6^2)``, and the result is
clipped to the joint limits of :mod:`.kinematics`.

**Global orientation** (:func:`sample_orientation`): ``R = Ry(yaw) Rx(pitch)`` maps the hand
frame into the camera frame, with ``yaw ~ N(0, 35^2)`` (palm toward the camera) or
``N(180, 35^2)`` (back of the hand) with equal probability, and ``pitch ~ N(0, 20^2)`` clipped
to +-45 degrees. There is no roll about the optical axis here: the in-plane rotation is a separate,
controlled parameter of the data generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import DOF_NAMES, N_DOF, clip_to_limits
from ..errors import UsageError

_FINGER_KEYS = ("index", "middle", "ring", "little")

PROTOTYPES_DEG: dict[str, dict[str, tuple[float, ...]]] = {
    "open": {"thumb": (0, 12, 5, 0, 5), **{f: (5, 8, 5, 3) for f in _FINGER_KEYS}},
    "relaxed": {"thumb": (15, 15, 15, 0, 15), **{f: (25, 3, 35, 20) for f in _FINGER_KEYS}},
    "fist": {"thumb": (45, 5, 50, 0, 40), **{f: (85, 0, 100, 65) for f in _FINGER_KEYS}},
    "pinch": {"thumb": (40, 25, 25, 0, 20), "index": (45, 0, 45, 30),
              **{f: (15, 5, 20, 10) for f in _FINGER_KEYS[1:]}},
    "pointing": {"thumb": (40, 5, 40, 0, 30), "index": (0, 0, 0, 0),
                 **{f: (80, 0, 95, 60) for f in _FINGER_KEYS[1:]}},
    "spread": {"thumb": (-10, 30, 0, 0, 0), **{f: (0, 18, 0, 0) for f in _FINGER_KEYS}},
}
"""The pose prototypes (degrees), by name."""

_FLEX_MASK = np.array([("flex" in n) for n in DOF_NAMES])


def prototype(name: str) -> np.ndarray:
    """The pose vector ``(21,)`` in radians of a named prototype."""
    if name not in PROTOTYPES_DEG:
        raise UsageError(f"unknown pose prototype {name!r}: expected one of {tuple(PROTOTYPES_DEG)}")
    p = PROTOTYPES_DEG[name]
    deg = list(p["thumb"]) + [a for f in _FINGER_KEYS for a in p[f]]
    return np.radians(np.array(deg, dtype=np.float64))


@dataclass(frozen=True)
class HandPose:
    """A pose vector ``angles (21,)`` in radians (order ``kinematics.DOF_NAMES``)."""

    angles: np.ndarray

    def __post_init__(self) -> None:
        a = np.asarray(self.angles, dtype=np.float64)
        if a.shape != (N_DOF,):
            raise ValueError(f"HandPose.angles must have shape ({N_DOF},), got {a.shape}")
        object.__setattr__(self, "angles", a)

    @classmethod
    def zero(cls) -> "HandPose":
        return cls(np.zeros(N_DOF))

    @classmethod
    def named(cls, name: str) -> "HandPose":
        return cls(clip_to_limits(prototype(name)))


def sample_pose(rng: np.random.Generator) -> HandPose:
    """Draw a pose from the documented distribution (module docstring)."""
    names = tuple(PROTOTYPES_DEG)
    a = prototype(names[int(rng.integers(len(names)))])
    if rng.uniform() < 0.6:
        b = prototype(names[int(rng.integers(len(names)))])
        t = rng.uniform()
        a = (1 - t) * a + t * b
    curl = np.radians(rng.normal(0.0, 10.0, size=5))
    finger_of = np.array([0] * 5 + [1 + i // 4 for i in range(16)])
    a = a + np.where(_FLEX_MASK, curl[finger_of], 0.0)
    a = a + np.radians(rng.normal(0.0, 6.0, size=N_DOF))
    return HandPose(clip_to_limits(a))


def rot_x_deg(a: float) -> np.ndarray:
    t = np.radians(a)
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y_deg(a: float) -> np.ndarray:
    t = np.radians(a)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def sample_orientation(rng: np.random.Generator) -> np.ndarray:
    """A rotation ``(3, 3)`` from the hand frame to the camera frame (module docstring)."""
    yaw = rng.normal(0.0, 35.0) + (180.0 if rng.uniform() < 0.5 else 0.0)
    pitch = float(np.clip(rng.normal(0.0, 20.0), -45.0, 45.0))
    return rot_y_deg(yaw) @ rot_x_deg(pitch)
