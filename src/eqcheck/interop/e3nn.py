"""e3nn ``Irreps`` read directly: :func:`from_e3nn` (modules: :func:`eqcheck.actions.e3nn_actions`).

An e3nn ``Irreps`` (``o3.Irreps("4x0e + 2x1o + 1x2e")``) becomes the eqcheck Representation of
the same text (:mod:`eqcheck.representations.parse`), of O(3) by default, or of E(3) (the translations act
trivially on features) or SO(3) (parity dropped) when asked. The basis is e3nn's: eqcheck's
real Wigner-D are e3nn's (:mod:`eqcheck.representations.wigner`; ``1o`` is ``(x, y, z)`` in e3nn 0.6, measured),
so features are compared component for component with no change of basis. Data written in the
textbook ``(y, z, x)`` order of the z-polar harmonics use ``"1o(z)"`` instead.

:func:`eqcheck.actions.e3nn_actions` reads a module's ``irreps_in`` / ``irreps_out`` (``o3.Linear``,
``nn.Gate``, ...) or ``irreps_in1`` / ``irreps_in2`` / ``irreps_out`` (tensor products: the
input action is a :class:`~eqcheck.actions.Pair` for ``module(x1, x2)`` called on a tuple).

>>> from e3nn import o3  # doctest: +SKIP
>>> from_e3nn(o3.Irreps("4x0e + 2x1o")).dim  # doctest: +SKIP
10
"""

from __future__ import annotations

from typing import Any

from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, Group
from eqcheck.representations import parse_rep

__all__ = ["from_e3nn", "is_e3nn_irreps"]


def is_e3nn_irreps(obj: Any) -> bool:
    """True for an e3nn ``Irreps`` or ``Irrep`` (checked without importing e3nn)."""
    return type(obj).__module__.startswith("e3nn.") and type(obj).__name__ in ("Irreps", "Irrep")


def from_e3nn(irreps: Any, group: Group | None = None):
    """The eqcheck Representation of an e3nn ``Irreps`` / ``Irrep`` (or its string), of ``group``
    (default O(3); E(3) / SE(3) and SO(3) accepted)."""
    if not (is_e3nn_irreps(irreps) or isinstance(irreps, str)):
        raise InvalidArgument(f"from_e3nn expects an e3nn Irreps (or its string), got {irreps!r} of type "
                              f"{type(irreps).__name__}")
    text = str(irreps).strip()
    if not text:
        raise InvalidArgument("from_e3nn: the Irreps is empty (dimension 0); there is nothing to act on")
    return parse_rep(text, O3() if group is None else group)
