"""Pose a hand: shape -> rest skeleton and rest mesh -> forward kinematics -> skinned mesh.

``articulate(pose, shape)`` returns ``vertices (V, 3)`` and ``joints (21, 3)`` in millimetres in
the hand frame (wrist at the origin, :mod:`.kinematics`). The mesh follows the skeleton by linear
blend skinning, so bending a joint bends the surface around it; the zero pose gives the rest mesh.
"""

from __future__ import annotations

import numpy as np

from .kinematics import forward_kinematics, rest_skeleton
from .pose import HandPose
from .shape import HandShape
from .skinning import linear_blend_skinning
from .template import Template, template


def articulate(pose: HandPose | np.ndarray | None = None, shape: HandShape | None = None,
               tpl: Template | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Skinned ``vertices (V, 3)`` and ``joints (21, 3)`` (mm, hand frame) of a posed hand."""
    tpl = tpl or template()
    shape = shape or HandShape()
    if pose is None:
        pose = HandPose.zero()
    angles = pose.angles if isinstance(pose, HandPose) else HandPose(np.asarray(pose)).angles
    sk = rest_skeleton(shape)
    rest = tpl.rest_vertices(skeleton=sk)
    joints, skin = forward_kinematics(angles, sk)
    return linear_blend_skinning(rest, tpl.weights, skin), joints
