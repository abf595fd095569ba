"""The procedural hand: skeleton, shape, pose, kinematics, template mesh and skinning.

>>> from eqhand.hand import articulate, HandPose
>>> vertices, joints = articulate(HandPose.named("fist"))
>>> vertices.shape, joints.shape
((954, 3), (21, 3))
"""

from .articulate import articulate
from .kinematics import DOF_LIMITS_DEG, DOF_NAMES, N_DOF, RestSkeleton, forward_kinematics, rest_skeleton
from .pose import PROTOTYPES_DEG, HandPose, sample_orientation, sample_pose
from .shape import HandShape, sample_shape
from .skeleton import FINGERS, JOINT_NAMES, N_JOINTS, PARENTS, finger_chain
from .skinning import linear_blend_skinning
from .template import DEFAULT_N_VERTICES, Template, template, topology_hash

__all__ = [
    "DEFAULT_N_VERTICES", "DOF_LIMITS_DEG", "DOF_NAMES", "FINGERS", "HandPose", "HandShape",
    "JOINT_NAMES", "N_DOF", "N_JOINTS", "PARENTS", "PROTOTYPES_DEG", "RestSkeleton", "Template",
    "articulate", "finger_chain", "forward_kinematics", "linear_blend_skinning", "rest_skeleton",
    "sample_orientation", "sample_pose", "sample_shape", "template", "topology_hash",
]
