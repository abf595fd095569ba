"""Representations from text: ``parse_rep(str(rep))`` rebuilds ``rep`` (same matrices).

Grammar (spaces are ignored around ``+``, ``*``, ``x`` and ``:``)::

    rep      := [group ":"] sum              group: a name parse_group reads (C8, SO(3), O(3), S5, ...)
    sum      := term ("+" term)*
    term     := [mult ("*" | "x")] body      mult: a positive integer; "x" is e3nn's "4x0e"
    body     := atom | "(" sum ")" | "(" sum ")x(" sum ")"   the last one: tensor product
              | "[" sum "]x[" sum "]" ...    outer product, one [..] per factor of a product group
    atom     := trivial | regular | vector | sign | irrep(k) | irrep(k+) | irrep(k-)
              | irrep(l)(z) | 1o | 2e | 1o(z)   e3nn irreps: degree and parity (O(3); for SO(3) and
                                                E(n) the rotation part)

Examples: ``"C8: 2*trivial+irrep(1)+regular"``, ``"SO(2): 4*irrep(1)"``, ``"O(3): 4x0e + 2x1o + 1x2e"``
(an e3nn ``Irreps`` string, read natively: e3nn's basis, ``1o`` = ``(x, y, z)``),
``"D4: irrep(1)+irrep(0-)"``, ``"S5 x SO(3): [vector]x[1o]"``, ``"E(3): 0e+1o"``.

>>> from eqcheck.groups import C
>>> rep = parse_rep("C8: 2*trivial + irrep(1) + regular")
>>> str(rep), rep.dim
('C8: 2*trivial+irrep(1)+regular', 12)
>>> parse_rep("O(3): 4x0e + 2x1o + 1x2e").dim
15
"""

from __future__ import annotations

import re

from eqcheck.errors import InvalidArgument
from eqcheck.groups import DirectProductGroup, Group, parse_group
from eqcheck.groups.names import split_top_level
from eqcheck.representations.base import direct_sum, regular, tensor, trivial, vector
from eqcheck.representations.irreps import irrep
from eqcheck.representations.products import outer
from eqcheck.representations.symmetric import sign

__all__ = ["parse_rep"]

_MULT = re.compile(r"^(\d+)\s*[*x]\s*(.+)$", re.S)
_E3NN = re.compile(r"^(\d+)([eo])(\(z\))?$")
_IRREP = re.compile(r"^irrep\((\d+)([+-]?)\)(\(z\))?$")
ATOMS = "trivial, regular, vector, sign, irrep(k), irrep(k+), irrep(k-), 1o, 2e, (a)x(b), [a]x[b]"


def parse_rep(text: str, group: Group | None = None):
    """The representation ``text`` describes (see the module docstring). ``group`` is needed when
    ``text`` has no ``"<group>:"`` prefix; with both, they must agree."""
    if not isinstance(text, str):
        raise InvalidArgument(f"parse_rep expects a string such as 'C8: regular', got {text!r}")
    head, sep, body = text.partition(":")
    if sep and not head.strip().startswith(("(", "[")):
        named = parse_group(head)
        if group is not None and named != group:
            raise InvalidArgument(f"parse_rep: the text names {named.name} but group={group.name} was given")
        group = named
    else:
        body = text
    if group is None:
        raise InvalidArgument(
            f"parse_rep({text!r}): no group; write it first ('C8: {text.strip()}') or pass group=...")
    return _sum(body, group, text)


def _sum(text: str, group: Group, whole: str):
    terms = [t.strip() for t in split_top_level(text, "+")]
    if not all(terms):
        raise InvalidArgument(f"parse_rep({whole!r}): an empty summand; write summands joined by '+'")
    reps = []
    for term in terms:
        mult, body = 1, term
        m = _MULT.match(term)
        if m and not _E3NN.match(term):
            mult, body = int(m.group(1)), m.group(2).strip()
            if mult < 1:
                raise InvalidArgument(f"parse_rep({whole!r}): multiplicity must be >= 1, got {term!r}")
        rep = _body(body, group, whole)
        reps += [rep] * mult
    return reps[0] if len(reps) == 1 else direct_sum(*reps)


def _body(text: str, group: Group, whole: str):
    if text.startswith("["):
        if not isinstance(group, DirectProductGroup):
            raise InvalidArgument(f"parse_rep({whole!r}): [a]x[b] is an outer product, for a product group; got {group.name}")
        parts = split_top_level(text, "x")
        if len(parts) != len(group.factors) or not all(p.strip().startswith("[") and p.strip().endswith("]") for p in parts):
            raise InvalidArgument(f"parse_rep({whole!r}): {group.name} needs {len(group.factors)} factors [..]x[..], got {text!r}")
        return outer(*(_sum(p.strip()[1:-1], f, whole) for p, f in zip(parts, group.factors)), group=group)
    if text.startswith("("):
        parts = [p.strip() for p in split_top_level(text, "x")]
        if all(p.startswith("(") and p.endswith(")") for p in parts):
            reps = [_sum(p[1:-1], group, whole) for p in parts]
            out = reps[0]
            for r in reps[1:]:
                out = tensor(out, r)
            return out
    return _atom(text, group, whole)


def _atom(text: str, group: Group, whole: str):
    try:
        if text == "trivial":
            return trivial(group)
        if text == "regular":
            return regular(group)
        if text == "vector":
            return vector(group)
        if text == "sign":
            return sign(group)
        m = _E3NN.match(text)
        if m:
            l, p, z = int(m.group(1)), 1 if m.group(2) == "e" else -1, "z" if m.group(3) else "y"
            if group.name == "SO(3)":
                return irrep(group, l, polar=z)
            return irrep(group, l, p, polar=z)
        m = _IRREP.match(text)
        if m:
            k, sgn, z = int(m.group(1)), m.group(2), "z" if m.group(3) else "y"
            parity = None if not sgn else (1 if sgn == "+" else -1)
            if group.name in ("O(3)",) and parity is None:
                raise InvalidArgument(f"O(3) irreps are written with their parity: '{k}e' or '{k}o'")
            return irrep(group, k, parity, polar=z) if z == "z" else irrep(group, k, parity)
    except InvalidArgument as e:
        raise InvalidArgument(f"parse_rep({whole!r}): {e}") from None
    raise InvalidArgument(f"parse_rep({whole!r}): unknown summand {text!r} for {group.name}; expected one of {ATOMS}")
