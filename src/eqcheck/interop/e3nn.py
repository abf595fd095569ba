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

A module's own declaration is read by :func:`module_irreps`, in e3nn's order (as
``e3nn.util.test.assert_equivariant`` reads it): ``irreps_in`` (a list: one Irreps per positional
argument, ``ReducedTensorProducts``), else ``irreps_in1`` and ``irreps_in2`` (``m(x1, x2)``: the
tensor products), else ``irreps`` (``BatchNorm``, ``Dropout``: the same on both sides); and
``irreps_out``, else ``irreps_outs`` (``Extract``: a tuple of outputs), else ``irreps``.

>>> from e3nn import o3  # doctest: +SKIP
>>> from_e3nn(o3.Irreps("4x0e + 2x1o")).dim  # doctest: +SKIP
10
>>> module_irreps(o3.FullyConnectedTensorProduct("2x1o", "1x1o", "1x0e"))  # doctest: +SKIP
((2x1o, 1x1o), 1x0e)
"""

from __future__ import annotations

from typing import Any

from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, Group
from eqcheck.representations import parse_rep

__all__ = ["from_e3nn", "is_e3nn_irreps", "module_irreps"]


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


def _irreps_like(v: Any) -> bool:
    return is_e3nn_irreps(v) or (isinstance(v, str) and bool(v.strip()))


def _several(v: Any) -> tuple[Any, ...] | None:
    """``v`` as a tuple of Irreps when it is a list / tuple of them (not an Irreps itself)."""
    if isinstance(v, (list, tuple)) and not is_e3nn_irreps(v) and v and all(_irreps_like(i) for i in v):
        return tuple(v)
    return None


def module_irreps(module: Any) -> tuple[Any, Any] | None:
    """``(irreps_in, irreps_out)`` declared by an e3nn-style module, or None when it declares
    none (see the module docstring for the attributes read). Each side is an ``Irreps`` (or its
    string) or a tuple of them: several positional inputs (``m(x1, x2)``) or several outputs."""
    def get(name: str) -> Any:
        try:
            return getattr(module, name, None)
        except Exception:  # noqa: BLE001 - a property that raises declares nothing
            return None

    ins = None
    v = get("irreps_in")
    if _irreps_like(v):
        ins = v
    elif _several(v) is not None:
        ins = _several(v)
    elif _irreps_like(get("irreps_in1")) and _irreps_like(get("irreps_in2")):
        ins = (get("irreps_in1"), get("irreps_in2"))
    elif _irreps_like(get("irreps")):
        ins = get("irreps")
    outs = None
    v = get("irreps_out")
    if _irreps_like(v):
        outs = v
    elif _several(v) is not None:
        outs = _several(v)
    elif _several(get("irreps_outs")) is not None:
        outs = _several(get("irreps_outs"))
    elif _irreps_like(get("irreps")):
        outs = get("irreps")
    if ins is None or outs is None:
        return None
    return ins, outs
