"""Groups from their names: ``parse_group(G.name) == G`` for every eqcheck group.

The names are the groups' own ``name`` attributes: ``C8``, ``SO(2)``, ``SO(3)``, ``D4``, ``O(2)``,
``O(3)``, ``S5``, ``E(3)`` / ``SE(3)`` / ``E(2)`` / ``SE(2)`` (optionally with a sampling box,
``E(3, box=2)``), and direct products joined by `` x `` (``SO(3) x S5``).

>>> parse_group("C8").name, parse_group("SO(3) x S4").name
('C8', 'SO(3) x S4')
"""

from __future__ import annotations

import re

from eqcheck.errors import InvalidArgument
from eqcheck.groups.base import Group
from eqcheck.groups.cyclic import C
from eqcheck.groups.dihedral import D
from eqcheck.groups.euclidean import E
from eqcheck.groups.finite3d import Octahedral
from eqcheck.groups.o2 import O2
from eqcheck.groups.o3 import O3
from eqcheck.groups.product import DirectProduct
from eqcheck.groups.so2 import SO2
from eqcheck.groups.so3 import SO3
from eqcheck.groups.symmetric import S

__all__ = ["parse_group", "split_top_level"]

KNOWN = ("C<N>, D<N>, S<n>, SO(2), SO(3), O(2), O(3), Octahedral, FullOctahedral, E(2), E(3), SE(2), SE(3) "
         "(E(3, box=2)), 'A x B'")


def split_top_level(text: str, sep: str) -> list[str]:
    """``text`` split at every ``sep`` outside parentheses and brackets."""
    parts, depth, start, i = [], 0, 0, 0
    while i < len(text):
        ch = text[i]
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif depth == 0 and text.startswith(sep, i):
            parts.append(text[start:i])
            i += len(sep)
            start = i
            continue
        i += 1
    parts.append(text[start:])
    return parts


def parse_group(name: str) -> Group:
    """The eqcheck group named ``name`` (see the module docstring); raises naming the known forms."""
    if not isinstance(name, str):
        raise InvalidArgument(f"a group name must be a string such as 'C8' or 'SO(3)', got {name!r}")
    text = name.strip()
    factors = split_top_level(text, " x ")
    if len(factors) > 1:
        return DirectProduct(*(parse_group(f) for f in factors))
    m = re.fullmatch(r"([CDS])(\d+)", text)
    if m:
        return {"C": C, "D": D, "S": S}[m.group(1)](int(m.group(2)))
    simple = {"SO(2)": SO2, "SO(3)": SO3, "O(2)": O2, "O(3)": O3, "Octahedral": Octahedral,
              "FullOctahedral": lambda: Octahedral(reflections=True)}
    if text in simple:
        return simple[text]()
    m = re.fullmatch(r"(S?E)\(([23])(?:,\s*box=([^)]+))?\)", text)
    if m:
        special, n = m.group(1) == "SE", int(m.group(2))
        box = float(m.group(3)) if m.group(3) else 1.0
        return E(n, box=box, reflections=not special)
    raise InvalidArgument(f"unknown group name {name!r}; expected one of {KNOWN}")
