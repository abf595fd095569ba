"""How group elements act on data: images (rotations, reflections), voxel grids, escnn field tensors,
feature vectors, points, tuples.

Every :class:`Action` has ``group``, ``name``, ``action(g, x)`` (pure), ``is_exact(g)``,
``validate(x)``, ``exact_elements()`` and ``mask(y)``; see :mod:`eqcheck.actions.base`.
"""

from eqcheck.actions.base import Action
from eqcheck.actions.fields import FieldTypeAction
from eqcheck.actions.image import ImageRotation
from eqcheck.actions.image_to_mesh import ImageToMesh
from eqcheck.actions.pair import Pair
from eqcheck.actions.permutation import EdgeIndexPermutation, EdgePermutation, NodePermutation
from eqcheck.actions.points import PointsRotation
from eqcheck.actions.product import ProductAction
from eqcheck.actions.reflection import ImageReflection
from eqcheck.actions.reps import RepAction, e3nn_actions
from eqcheck.actions.structured import Structured
from eqcheck.actions.translation import Positions, PseudoVectors, Vectors
from eqcheck.actions.trivial import Trivial
from eqcheck.actions.voxel import VoxelRotation

__all__ = [
    "Action",
    "ImageRotation",
    "FieldTypeAction",
    "RepAction",
    "e3nn_actions",
    "PointsRotation",
    "Pair",
    "Trivial",
    "Structured",
    "ImageToMesh",
    "ImageReflection",
    "VoxelRotation",
    "Positions",
    "Vectors",
    "PseudoVectors",
    "NodePermutation",
    "EdgePermutation",
    "EdgeIndexPermutation",
    "ProductAction",
]
