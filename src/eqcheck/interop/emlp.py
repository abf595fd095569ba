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

A module's declaration is read by :func:`module_reps`: emlp's own ``EMLP`` keeps its bound reps
as ``rep_in`` / ``rep_out``; any module may do the same.

>>> import emlp.groups as eg  # doctest: +SKIP
>>> eqcheck_group_of(eg.O(3)).name  # doctest: +SKIP
'O(3)'
"""

from __future__ import annotations

from typing import Any

from eqcheck.errors import InvalidArgument
from eqcheck.groups import O2, O3, SO2, SO3, C, Group, S

__all__ = ["eqcheck_group_of", "emlp_group_of", "is_emlp_rep", "module_reps"]


def is_emlp_rep(rep: Any) -> bool:
    """True for an emlp ``Rep`` (checked without importing emlp)."""
    return type(rep).__module__.startswith("emlp.") and hasattr(rep, "rho_dense")


def module_reps(module: Any) -> tuple[Any, Any] | None:
    """``(rep_in, rep_out)`` of a module that keeps emlp reps as ``rep_in`` / ``rep_out``
    (``emlp.nn.pytorch.EMLP``), or None."""
    reps = getattr(module, "rep_in", None), getattr(module, "rep_out", None)
    return reps if all(is_emlp_rep(r) for r in reps) else None


def _emlp_groups_in(rep: Any) -> list[Any]:
    """The emlp groups bound anywhere in ``rep`` (ScalarRep's ``G`` is a shared global: skipped)."""
    found = []
    if type(rep).__name__ != "ScalarRep" and getattr(rep, "G", None) is not None:
        found.append(rep.G)
    sub = getattr(rep, "reps", None)
    if isinstance(sub, dict):
        for r in sub:
            found += _emlp_groups_in(r)
    return found


def emlp_group_of(rep: Any) -> Any | None:
    """The emlp group ``rep`` is bound to, or ``None`` (unbound, or scalars only)."""
    groups = _emlp_groups_in(rep)
    for G in groups[1:]:
        if G != groups[0]:
            raise InvalidArgument(f"emlp rep {rep} mixes groups {groups[0]} and {G}; bind it to one group")
    return groups[0] if groups else None


def eqcheck_group_of(G: Any) -> Group:
    """The eqcheck group whose elements an emlp group ``G``'s reps are evaluated at (table above)."""
    kind, args = type(G).__name__, tuple(getattr(G, "args", ()))
    if kind == "SO" and args in ((2,), (3,)):
        return SO2() if args == (2,) else SO3()
    if kind == "O" and args in ((2,), (3,)):  # with reflections: rho(M) at the element's orthogonal matrix
        return O2() if args == (2,) else O3()
    if kind == "S" and len(args) == 1:  # emlp's V of S(n) is the permutation matrix
        return S(int(args[0]))
    if kind == "Z" and len(args) == 1:
        return C(int(args[0]))
    raise InvalidArgument(
        f"RepAction reads emlp reps of SO(2), O(2), SO(3), O(3), S(n) and Z(n); got a rep of "
        f"{G}. Wrap other groups in an eqcheck Representation instead"
    )
