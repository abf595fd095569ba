r"""The representation chain of a sequential model: stage ``i``'s output is stage ``i+1``'s input.

For consecutive stages ``a, b`` of a model with symmetry group ``C_N`` the chain holds when

.. math::

    \rho^{a}_\mathrm{out}(g) = \rho^{b}_\mathrm{in}(g) \qquad \text{for the generator } g \text{ of } C_N

(and so for every element: both sides are homomorphisms). Each side is evaluated through the
canonical embedding ``C_N -> SO(2) -> SO(3)`` (``theta -> R(theta) -> Rz(theta)``), which is how a C8
element acts on the vector map's SO(2) vectors and on the decoder's SO(3) points: the link
``k (irrep(1) + trivial)`` of SO(2) ``==`` ``k vector`` of SO(3) holds because
``Rz(theta) = diag(R(theta), 1)``.

Declarations are eqcheck :class:`~eqcheck.representations.Representation` s (``in_rep`` /
``out_rep``; ``str(rep)`` is their parsable text, ``eqcheck.parse_rep(str(rep))`` gives them
back). Links between fields on the pixel grid (escnn ``FieldType`` s: the encoder's latent and the
vector map's input, whose action also moves pixels) are compared as escnn types.

The comparison walks both representations' summands and compares the blocks whose boundaries
agree, so ``954 * vector`` costs 954 3x3 comparisons, not one ``2862 x 2862`` matrix.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch

from eqcheck.check.declarations import first_declared
from eqcheck.groups import Element
from eqcheck.representations import Representation
from eqhand.errors import UsageError

__all__ = ["RepresentationMismatch", "same_on", "check_chain", "declared"]


class RepresentationMismatch(UsageError):
    """Two consecutive stages disagree: the first's ``out_rep`` is not the second's ``in_rep``."""


def _blocks(rep: Representation) -> list[Representation]:
    return rep.flat_parts()


def same_on(a: Representation, b: Representation, g: Element, atol: float = 1e-12) -> bool:
    """``a(g) == b(g)`` (to ``atol``), compared block by block where the summands' boundaries agree."""
    if a.dim != b.dim:
        return False
    pa, pb = _blocks(a), _blocks(b)
    cache: dict[int, torch.Tensor] = {}

    def mat(r: Representation) -> torch.Tensor:
        if id(r) not in cache:
            cache[id(r)] = r(g)
        return cache[id(r)]

    i = j = 0
    while i < len(pa):
        ga, gb = [pa[i]], [pb[j]]
        da, db = pa[i].dim, pb[j].dim
        i, j = i + 1, j + 1
        while da != db:
            if da < db:
                ga.append(pa[i])
                da += pa[i].dim
                i += 1
            else:
                gb.append(pb[j])
                db += pb[j].dim
                j += 1
        ma = torch.block_diag(*[mat(r) for r in ga])
        mb = torch.block_diag(*[mat(r) for r in gb])
        if not torch.allclose(ma, mb, rtol=0.0, atol=atol):
            return False
    return True


def declared(stage: Any, side: str) -> Any:
    """A stage's declaration on ``side`` (``"in"`` or ``"out"``): its ``{side}_rep`` or escnn
    ``{side}_type``, read as eqcheck reads it (:func:`eqcheck.check.declarations.first_declared`)."""
    return first_declared(stage, (f"{side}_rep", f"{side}_type"))


def _text(decl: Any) -> str:
    return str(decl) if isinstance(decl, Representation) else f"escnn {decl}"


def check_chain(stages: Mapping[str, Any], generator: Element) -> None:
    """Raise :class:`RepresentationMismatch` unless each stage's ``out`` declaration equals the next
    stage's ``in`` declaration on ``generator`` (see the module docstring)."""
    names = list(stages)
    for left, right in zip(names[:-1], names[1:]):
        out, inp = declared(stages[left], "out"), declared(stages[right], "in")
        if out is None or inp is None:
            missing = f"{left}.out_rep" if out is None else f"{right}.in_rep"
            raise RepresentationMismatch(
                f"the {left} -> {right} link is not declared: {missing} is missing; give the stage "
                f"`in_rep` / `out_rep` attributes (eqcheck Representations)")
        if isinstance(out, Representation) and isinstance(inp, Representation):
            ok = same_on(out, inp, generator)
        elif isinstance(out, Representation) or isinstance(inp, Representation):
            ok = False  # a field on the pixel grid never equals a representation on points
        else:
            ok = out == inp
        if not ok:
            raise RepresentationMismatch(
                f"stage {left!r} produces {_text(out)} but stage {right!r} expects {_text(inp)} "
                f"(compared on {generator.label}); build {right!r} for {left!r}'s output, e.g. from the "
                f"same EqHandConfig")
