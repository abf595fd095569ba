"""Thin adapters between eqcheck and the field's libraries: escnn (groups, representations,
FieldTypes), e3nn (``Irreps``), emlp (reps, in :mod:`eqcheck.actions.reps`).

Each adapter imports its library inside its functions: ``import eqcheck`` never imports escnn
(which switches jax to float64 process-wide) or e3nn.
"""

__all__: list[str] = []
