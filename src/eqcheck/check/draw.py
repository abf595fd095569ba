"""Inputs drawn from a declaration, for a check given none: :func:`draw_input`.

A check of ``f(rho_in(g) x) == rho_out(g) f(x)`` needs an ``x``. When the input action says what
its data look like, ``x`` is drawn from it, seeded, as the field's libraries do:

=================================  ==================================================================
input action                       drawn ``x`` (standard normal entries, ``generator`` seeded)
=================================  ==================================================================
``RepAction`` (an e3nn ``Irreps``, ``(batch, *shape)``: e3nn's ``Irreps.randn(batch, -1)`` (its
an eqcheck Representation or its    "component" normalisation), emlp reps the same
text, an emlp ``Rep``)
``FieldTypeAction`` (escnn)        ``(batch, C, S, S)`` / ``(batch, C, S, S, S)`` with ``S = 17`` in 2D,
                                   ``9`` in 3D: odd (``2^k + 1``), so the quarter turns (and the
                                   cube's symmetries) are exact permutations of the grid even after
                                   stride-2 layers (ENVIRONMENT.md)
``Pair`` of drawable actions       a tuple, one draw per component (``m(x1, x2)`` for two inputs)
``Structured`` of drawable ones    a dict, one draw per field
=================================  ==================================================================

Anything else (an image rotation with no channel count, the trivial action, positions with no
number of points) is refused with :class:`~eqcheck.errors.InvalidArgument` naming the action and
the fix (pass ``inputs=``). ``batch`` defaults to 4 for feature vectors and 2 for grids.

>>> import torch
>>> from eqcheck.actions import RepAction
>>> x = draw_input(RepAction("O(3): 4x0e + 2x1o"), seed=0, dtype=torch.float64)
>>> tuple(x.shape), x.dtype
((4, 10), torch.float64)
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck import actions
from eqcheck.errors import InvalidArgument

__all__ = ["draw_input", "GRID_SIZE", "BATCH"]

#: The side of a drawn grid, by the gspace's dimension: odd, so rotations about the centre by
#: quarter turns permute the pixels exactly, also after stride-2 layers (17 -> 9 -> 5 -> 3).
GRID_SIZE = {2: 17, 3: 9}
#: The batch of a drawn input: feature vectors, grids.
BATCH = {"vector": 4, "grid": 2}


def _normal(shape: tuple[int, ...], gen: torch.Generator, dtype: torch.dtype, device: Any) -> torch.Tensor:
    x = torch.randn(shape, generator=gen, dtype=torch.float64)  # the same draw in every dtype
    return x.to(dtype=dtype, device=device)


def _draw(action: Any, gen: torch.Generator, dtype: torch.dtype, device: Any, batch: int | None) -> Any:
    if isinstance(action, actions.RepAction):
        return _normal((batch or BATCH["vector"], *action.shape), gen, dtype, device)
    if isinstance(action, actions.FieldTypeAction):
        d = action.grid_dim
        if d not in GRID_SIZE:
            raise InvalidArgument(f"draw_input: no grid size for escnn fields on R^{d}; pass inputs=...")
        size = GRID_SIZE[d] if action.spatial is not False else None
        shape = (batch or BATCH["grid"], action.field_type.size) + ((size,) * d if size else ())
        return _normal(shape, gen, dtype, device)
    if isinstance(action, actions.Pair):
        return tuple(_draw(a, gen, dtype, device, batch) for a in action.actions)
    if isinstance(action, actions.Structured):
        return {k: _draw(a, gen, dtype, device, batch) for k, a in action.fields.items()}
    raise InvalidArgument(
        f"inputs is missing and cannot be drawn from {action.name}: it does not say the shape of its data. "
        f"Pass inputs=... (a tensor the model accepts), or declare the input as a representation "
        f"(RepAction, an e3nn Irreps, an emlp Rep) or an escnn FieldType, which eqcheck can draw from"
    )


def draw_input(action: Any, *, seed: int, dtype: torch.dtype, device: Any = None, batch: int | None = None) -> Any:
    """A standard-normal input for ``action`` (see the module table), drawn with ``seed``: the
    same ``seed`` gives the same input (drawn in float64, then cast to ``dtype``)."""
    if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
        raise InvalidArgument(f"draw_input: dtype must be a floating torch dtype, got {dtype!r}")
    gen = torch.Generator().manual_seed(int(seed))
    return _draw(action, gen, dtype, device, batch)
