"""Groups and their elements: rotations ``C(N)``, ``SO2()``, ``SO3()``; rotations and reflections
``D(N)``, ``O2()``, ``O3()`` (parity); rigid motions ``E(n, box=)`` (translations); permutations
``S(n)``; direct products ``DirectProduct(SO3(), S(5))``; ``parse_group(name)``.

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
from eqcheck.groups.dihedral import D, DihedralGroup
from eqcheck.groups.o2 import O2, O2Group
from eqcheck.groups.o3 import O3, O3Group
from eqcheck.groups.symmetric import S, SymmetricGroup
from eqcheck.groups.euclidean import E, EuclideanGroup
from eqcheck.groups.product import DirectProduct, DirectProductGroup
from eqcheck.groups.finite3d import MatrixGroup, Octahedral
from eqcheck.groups.names import parse_group

__all__ = ["C", "SO2", "SO3", "D", "O2", "O3", "S", "E", "DirectProduct", "Octahedral", "MatrixGroup", "parse_group", "Group", "Element",
           "CyclicGroup", "SO2Group", "SO3Group", "DihedralGroup", "O2Group", "O3Group", "SymmetricGroup",
           "EuclideanGroup", "DirectProductGroup", "embed"]


def embed(g: Element, group: Group) -> Element:
    """``g`` carried into ``group`` by the canonical embedding (``group.coerce(g)``)."""
    return group.coerce(g)
