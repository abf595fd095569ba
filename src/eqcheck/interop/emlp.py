"""emlp reps read directly: the group map and the rep test (the matrices are evaluated by
:class:`eqcheck.actions.RepAction`, in float64, cross-checked against emlp's ``rho_dense``).

======================  ===================  ======================================
emlp group              eqcheck group        matrix fed to ``rep.rho(M)``
======================  ===================  ======================================
``SO(2)``, ``SO(3)``    ``SO2()``, ``SO3()``   the rotation
``O(2)``, ``O(3)``      ``O2()``, ``O3()``     ``R(theta) F^f``, ``s R`` (reflections, inversion)
``S(n)``                ``S(n)``               the permutation matrix ``P e_j = e_{p(j)}``
``Z(n)``                ``C(n)``               the k-th power of emlp's cyclic generator
======================  ===================  ======================================

>>> import emlp.groups as eg  # doctest: +SKIP
>>> eqcheck_group_of(eg.O(3)).name  # doctest: +SKIP
'O(3)'
"""

from __future__ import annotations

from typing import Any

from eqcheck.actions.reps import _eqcheck_group_of_emlp, emlp_group_of, is_emlp_rep
from eqcheck.groups import Group

__all__ = ["eqcheck_group_of", "emlp_group_of", "is_emlp_rep"]


def eqcheck_group_of(G: Any) -> Group:
    """The eqcheck group whose elements an emlp group ``G``'s reps are evaluated at (table above)."""
    return _eqcheck_group_of_emlp(G)
