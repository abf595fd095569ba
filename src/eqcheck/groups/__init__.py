"""Groups of rotations and their elements: ``C(N)``, ``SO2()``, ``SO3()``.

Every group has ``identity()``, ``compose(a, b)``, ``inverse(a)``, a Haar ``sample(n, generator)``
and named parametrisations (``element(index=)``, ``radians=``, ``degrees=``, ``matrix=``,
``quaternion=`` for SO(3)); finite groups list ``elements()``. Elements are frozen and hashable,
carry ``.matrix`` (float64, the defining representation), ``.radians``, ``.index`` (C_N) and
``.label``. The canonical embedding ``C_N -> SO(2) -> SO(3)`` is ``theta -> R(theta) -> Rz(theta)``
(``SO2().from_planar(g)``, ``SO3().from_planar(g)``, or ``G.coerce(g)``).
"""

from eqcheck.groups.base import Element, Group
from eqcheck.groups.cyclic import C, CyclicGroup
from eqcheck.groups.so2 import SO2, SO2Group
from eqcheck.groups.so3 import SO3, SO3Group

__all__ = ["C", "SO2", "SO3", "Group", "Element", "CyclicGroup", "SO2Group", "SO3Group", "embed"]


def embed(g: Element, group: Group) -> Element:
    """``g`` carried into ``group`` by the canonical embedding (``group.coerce(g)``)."""
    return group.coerce(g)
