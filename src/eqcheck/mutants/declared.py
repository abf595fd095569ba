r"""What a module declares about the data it maps, read as a mutant needs it.

A mutant is applied at one module, on its output (or its input), and only where it is *meant to*
break the module's declared law ``f(rho_in(g) x) = rho_out(g) f(x)``. To know that, it needs the
kind of data on that side and the group that acts:

================  =====================================================  ===========================
``kind``          declared as                                            data layout
================  =====================================================  ===========================
``"image"``       escnn ``in_type``: trivial fields on a 2D gspace       ``(B, C, H, W)``
``"regular"``     escnn ``out_type``: regular fields of C_N              ``(B, F * N, ...)``
``"vectors"``     ``out_rep``: copies of V of SO(2) (C_N acting)          ``(..., n, 2)``
``"points_z"``    ``out_rep``: copies of V + Scalar of SO(2)             ``(..., n, 3)``: x, y, z
``"points3"``     ``out_rep``: copies of V of SO(3) (or any 3-dim rep)   ``(..., n, 3)``
================  =====================================================  ===========================

The acting group is the smallest one declared: a module whose input is an escnn C_N field type is
tested under C_N, even when its ``out_rep`` is written over SO(2) (eqhand's vector map), because no
other element can act on its input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

__all__ = ["Signature", "read_signature"]


@dataclass(frozen=True)
class Signature:
    """The declared sides of one module.

    - ``in_kind`` / ``out_kind``: one of the kinds above, or ``None`` (nothing a mutant knows).
    - ``group``: ``"C8"``, ``"SO(2)"``, ``"SO(3)"`` ...; ``order``: N for C_N, else ``None``.
    - ``where``: the module's class name, for messages.
    """

    in_kind: str | None
    out_kind: str | None
    group: str | None
    order: int | None
    where: str

    def describe(self) -> str:
        return f"{self.where}: in {self.in_kind or '?'}, out {self.out_kind or '?'}, group {self.group or '?'}"


def _escnn_cyclic(field_type: Any) -> int | None:
    """N when ``field_type`` is an escnn FieldType over C_N acting on the plane, else None."""
    gspace = getattr(field_type, "gspace", None)
    group = getattr(gspace, "fibergroup", None)
    if group is None or type(group).__name__ != "CyclicGroup" or getattr(gspace, "dimensionality", None) != 2:
        return None
    return int(group.order())


def _escnn_kind(field_type: Any, side: str) -> str | None:
    reps = getattr(field_type, "representations", None)
    if not reps or _escnn_cyclic(field_type) is None:
        return None
    names = {r.name for r in reps}
    if side == "in" and names == {"irrep_0"}:
        return "image"
    if side == "out" and names == {"regular"}:
        return "regular"
    return None


def _rep_group(rep: Any) -> tuple[str | None, int | None]:
    """(group name, order) of an emlp Rep or an eqcheck Representation."""
    group = getattr(rep, "group", None)  # eqcheck Representation
    if group is not None and hasattr(group, "name"):
        return str(group.name), getattr(group, "N", None)
    try:
        from eqcheck.interop.emlp import emlp_group_of, is_emlp_rep
    except ImportError:  # pragma: no cover - emlp missing
        return None, None
    if not is_emlp_rep(rep):
        return None, None
    G = emlp_group_of(rep)
    if G is None:
        return None, None
    name = type(G).__name__
    d = getattr(G, "d", None)
    if name == "SO" and d in (2, 3):
        return f"SO({d})", None
    return str(G), None


def _dims(rep: Any, mult: int = 1) -> tuple[int, int]:
    """(scalar dimensions, dimensions in larger irreducible parts) of a representation, whatever
    the nesting: an emlp SumRep (``reps``: {summand: multiplicity}, summands possibly sums
    themselves, e.g. ``n * (V + Scalar)``) or an eqcheck Representation (``flat_parts``)."""
    parts = getattr(rep, "reps", None)
    if isinstance(parts, dict) and parts:
        totals = [_dims(leaf, mult * m) for leaf, m in parts.items()]
        return sum(t[0] for t in totals), sum(t[1] for t in totals)
    if callable(getattr(rep, "flat_parts", None)) and getattr(rep, "parts", None):
        totals = [_dims(leaf, mult) for leaf in rep.flat_parts()]
        return sum(t[0] for t in totals), sum(t[1] for t in totals)
    size = rep.size() if callable(getattr(rep, "size", None)) else getattr(rep, "dim", 0)
    return (mult, 0) if size == 1 else (0, mult * int(size))


def _rep_kind(rep: Any, group: str | None) -> str | None:
    size = rep.size() if callable(getattr(rep, "size", None)) else getattr(rep, "dim", None)
    if not isinstance(size, int) or group is None:
        return None
    scalars, vectors = _dims(rep)
    if group == "SO(2)":
        if scalars == 0 and size % 2 == 0:
            return "vectors"
        if scalars and 2 * scalars == vectors and size % 3 == 0:
            return "points_z"
        return None
    if group == "SO(3)" and size % 3 == 0 and scalars == 0:
        return "points3"
    return None


def read_signature(module: torch.nn.Module) -> Signature:
    """The :class:`Signature` of ``module`` from its ``in_type``/``out_type`` (escnn) or
    ``in_rep``/``out_rep`` (emlp Rep or eqcheck Representation)."""
    where = type(module).__name__
    in_type, out_type = getattr(module, "in_type", None), getattr(module, "out_type", None)
    in_kind = _escnn_kind(in_type, "in") if in_type is not None else None
    out_kind = _escnn_kind(out_type, "out") if out_type is not None else None
    order = _escnn_cyclic(in_type) if in_type is not None else None
    if order is None and out_type is not None:
        order = _escnn_cyclic(out_type)
    group = f"C{order}" if order is not None else None
    if out_kind is None:
        try:
            out_rep = getattr(module, "out_rep", None)
        except Exception:  # noqa: BLE001 - a lazy declaration that fails is no declaration
            out_rep = None
        if out_rep is not None:
            rep_group, rep_order = _rep_group(out_rep)
            out_kind = _rep_kind(out_rep, rep_group)
            if group is None:
                try:
                    in_rep = getattr(module, "in_rep", None)
                except Exception:  # noqa: BLE001
                    in_rep = None
                in_group = _rep_group(in_rep)[0] if in_rep is not None else None
                # the smaller declared group acts: SO(2) inside SO(3) when the input says so
                group = in_group if in_group == "SO(2)" and rep_group == "SO(3)" else rep_group
                order = rep_order
            if out_kind == "points_z" and group != "SO(2)":
                out_kind = None
    return Signature(in_kind, out_kind, group, order, where)
