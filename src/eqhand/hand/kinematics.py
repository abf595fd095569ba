"""Forward kinematics of the procedural right hand: 21 degrees of freedom with joint limits.

**Hand frame.** Millimetres, the wrist joint at the origin, fingers pointing along ``-y``, the palm
facing ``-z`` and the thumb on the ``+x`` side. Seen through an unrotated camera (x right, y down,
z forward, docs/CONVENTIONS.md) this is an upright right hand showing its palm.

**Degrees of freedom** (``DOF_NAMES``, radians in the pose vector, limits in ``DOF_LIMITS_DEG``):

* thumb: CMC flexion and abduction, MCP flexion and abduction, IP flexion (5);
* index, middle, ring, little: MCP flexion and abduction (spread), PIP flexion, DIP flexion (4 each).

Each joint ``j`` carries a frame ``G_j = G_parent(j) T(offset_j) R_rest_j R_pose_j`` (4x4); in a
joint's own frame the bone points along ``-y``, flexion is a rotation about ``+x`` (it moves the
child toward the palmar side ``-z``) and abduction a rotation about ``+z``. A positive spread moves a
finger away from the middle finger. The skinning transform of joint ``j`` is
``G_j(pose) G_j(rest)^-1``; linear blend skinning (:mod:`eqhand.hand.skinning`) applies it.

Shapes: ``angles (21,)``; joints ``(21, 3)``; frames and skinning transforms ``(21, 4, 4)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shape import HandShape
from .skeleton import FINGERS, N_JOINTS, PARENTS, finger_chain

DOF_NAMES: tuple[str, ...] = (
    "thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp_flex", "thumb_mcp_abd", "thumb_ip_flex",
) + tuple(
    f"{finger}_{dof}"
    for finger in FINGERS[1:]
    for dof in ("mcp_flex", "mcp_spread", "pip_flex", "dip_flex")
)
"""The 21 pose angles, in pose-vector order."""

N_DOF: int = len(DOF_NAMES)

_LIMITS = {
    "thumb_cmc_flex": (-20.0, 60.0),
    "thumb_cmc_abd": (-15.0, 30.0),
    "thumb_mcp_flex": (-10.0, 65.0),
    "thumb_mcp_abd": (-10.0, 10.0),
    "thumb_ip_flex": (-15.0, 85.0),
    "mcp_flex": (-20.0, 90.0),
    "mcp_spread": (-15.0, 20.0),
    "pip_flex": (-5.0, 110.0),
    "dip_flex": (-5.0, 80.0),
}

DOF_LIMITS_DEG: np.ndarray = np.array(
    [_LIMITS[n] if n.startswith("thumb") else _LIMITS[n.split("_", 1)[1]] for n in DOF_NAMES],
    dtype=np.float64,
)
"""``(21, 2)`` lower and upper joint limits in degrees."""

# Mean proportions (mm, 180 mm hand). MCP joint centres in the hand frame, phalanx lengths
# (proximal, middle, distal up to the tip) and the rest splay about +z (degrees).
_MCP_MM = {
    "index": (27.0, -89.0, 0.0),
    "middle": (8.0, -92.0, 0.0),
    "ring": (-11.0, -87.0, 0.0),
    "little": (-28.0, -79.0, 0.0),
}
_PHALANGES_MM = {
    "thumb": (42.0, 30.0, 25.0),
    "index": (40.0, 23.0, 19.0),
    "middle": (43.0, 26.0, 19.0),
    "ring": (40.0, 25.0, 18.0),
    "little": (32.0, 19.0, 16.0),
}
_SPLAY_DEG = {"index": 5.0, "middle": 0.0, "ring": -5.0, "little": -11.0}
_SPREAD_SIGN = {"index": 1.0, "middle": 1.0, "ring": -1.0, "little": -1.0}
_THUMB_CMC_MM = (20.0, -22.0, -6.0)
_THUMB_DIRECTION = (0.50, -0.80, -0.33)  # rest direction of the thumb metacarpal
_THUMB_PALMAR = (-0.55, 0.0, -0.83)  # the direction the thumb flexes toward (across the palm)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def thumb_rest_rotation() -> np.ndarray:
    """Rotation whose columns are the thumb frame's axes in the hand frame.

    Its ``-y`` axis is the rest thumb direction; its ``-z`` axis, the thumb's palmar side, points
    across the palm so that flexion (about local ``+x``) brings the thumb in front of the palm.
    """
    ey = -_unit(_THUMB_DIRECTION)
    palmar = _unit(_THUMB_PALMAR)
    ez = -(palmar - palmar.dot(ey) * ey)
    ez /= np.linalg.norm(ez)
    ex = np.cross(ey, ez)
    return np.stack([ex, ey, ez], axis=1)


@dataclass(frozen=True)
class RestSkeleton:
    """The rest pose of one hand shape.

    ``offsets (21, 3)``: joint position in the parent's frame; ``rest_local (21, 3, 3)``: rest
    rotation relative to the parent; ``frames (21, 4, 4)``: global rest frames; ``lengths (21,)``:
    length of the bone that starts at each joint (0 for the wrist and the tips).
    """

    shape: HandShape
    offsets: np.ndarray
    rest_local: np.ndarray
    frames: np.ndarray
    lengths: np.ndarray

    @property
    def joints(self) -> np.ndarray:
        """Rest joint positions ``(21, 3)`` in mm."""
        return self.frames[:, :3, 3].copy()


def rest_skeleton(shape: HandShape | None = None) -> RestSkeleton:
    """Build the rest skeleton of a hand shape (mm, hand frame)."""
    shape = shape or HandShape()
    s = shape.scale
    offsets = np.zeros((N_JOINTS, 3))
    rest_local = np.tile(np.eye(3), (N_JOINTS, 1, 1))
    lengths = np.zeros(N_JOINTS)
    for f, finger in enumerate(FINGERS):
        chain = finger_chain(finger)
        phal = np.array(_PHALANGES_MM[finger]) * s * shape.finger_length[f]
        if finger == "thumb":
            base = np.array(_THUMB_CMC_MM) * s * np.array([shape.palm_width, 1.0, shape.palm_thickness])
            rest_local[chain[0]] = thumb_rest_rotation()
        else:
            base = np.array(_MCP_MM[finger]) * s * np.array([shape.palm_width, shape.palm_length, 1.0])
            rest_local[chain[0]] = rot_z(np.radians(_SPLAY_DEG[finger]))
        offsets[chain[0]] = base
        for i in range(3):
            lengths[chain[i]] = phal[i]
            offsets[chain[i + 1]] = (0.0, -phal[i], 0.0)
    frames = _compose(offsets, rest_local, np.tile(np.eye(3), (N_JOINTS, 1, 1)))
    return RestSkeleton(shape, offsets, rest_local, frames, lengths)


def _compose(offsets: np.ndarray, rest_local: np.ndarray, pose_local: np.ndarray) -> np.ndarray:
    frames = np.zeros((N_JOINTS, 4, 4))
    for j in range(N_JOINTS):
        local = np.eye(4)
        local[:3, :3] = rest_local[j] @ pose_local[j]
        local[:3, 3] = offsets[j]
        p = PARENTS[j]
        frames[j] = local if p < 0 else frames[p] @ local
    return frames


def clip_to_limits(angles: np.ndarray) -> np.ndarray:
    """Clip a pose vector ``(21,)`` (radians) to ``DOF_LIMITS_DEG``."""
    angles = _check_angles(angles)
    lim = np.radians(DOF_LIMITS_DEG)
    return np.clip(angles, lim[:, 0], lim[:, 1])


def _check_angles(angles) -> np.ndarray:
    a = np.asarray(angles, dtype=np.float64)
    if a.shape != (N_DOF,):
        raise ValueError(f"pose angles must have shape ({N_DOF},) (see DOF_NAMES), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("pose angles contain NaN or inf")
    return a


def local_pose_rotations(angles: np.ndarray) -> np.ndarray:
    """The per-joint pose rotations ``R_pose_j`` ``(21, 3, 3)`` for a pose vector (radians)."""
    a = _check_angles(angles)
    rot = np.tile(np.eye(3), (N_JOINTS, 1, 1))
    t = finger_chain("thumb")
    rot[t[0]] = rot_z(a[1]) @ rot_x(a[0])
    rot[t[1]] = rot_z(a[3]) @ rot_x(a[2])
    rot[t[2]] = rot_x(a[4])
    for f, finger in enumerate(FINGERS[1:], start=1):
        c = finger_chain(finger)
        k = 5 + 4 * (f - 1)
        rot[c[0]] = rot_z(_SPREAD_SIGN[finger] * a[k + 1]) @ rot_x(a[k])
        rot[c[1]] = rot_x(a[k + 2])
        rot[c[2]] = rot_x(a[k + 3])
    return rot


def forward_kinematics(angles: np.ndarray, skeleton: RestSkeleton) -> tuple[np.ndarray, np.ndarray]:
    """Posed joints and skinning transforms.

    Returns ``joints (21, 3)`` (mm, hand frame, wrist at the origin) and ``skin (21, 4, 4)`` with
    ``skin[j] = G_j(pose) @ inv(G_j(rest))``: a rest-pose point rigidly attached to joint ``j``'s
    bone moves to ``skin[j] @ [p, 1]``. The zero pose gives the rest joints and identities.
    """
    frames = _compose(skeleton.offsets, skeleton.rest_local, local_pose_rotations(angles))
    skin = frames @ np.linalg.inv(skeleton.frames)
    return frames[:, :3, 3].copy(), skin
