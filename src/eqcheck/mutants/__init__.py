"""Equivariance mutation testing: broken variants of a user's model, to test the tests.

A *mutant* is one deliberate break of a module's declared law ``f(rho_in(g) x) = rho_out(g) f(x)``,
applied as a forward hook at one module (:mod:`eqcheck.mutants.kinds` lists the kinds and which
group elements each breaks). A test suite *kills* a mutant when some test fails with it installed;
the *mutation score* is the fraction of applicable mutants killed. A suite that checks only the
quarter turns of a C8 model survives the mutants that commute with C4 (fibre pairs swapped, the x5
automorphism, a component-wise tanh on vectors): the score shows what the suite cannot see.

* In a test: ``with eqcheck.mutants.installed("Encoder/fibre-pair-swap"): ...``.
* With pytest: ``pytest --eqcheck-mutant=Encoder/fibre-pair-swap properties/``.
* Every applicable mutant, one pytest subprocess each, score and survivors printed, a JSON record
  written to ``reports/mutants.json`` (resumable): ``eqcheck mutate --target Encoder -- properties/``.
"""

from __future__ import annotations

from contextlib import contextmanager
from collections.abc import Iterator

from eqcheck.mutants.declared import Signature, read_signature
from eqcheck.mutants.hooks import Mutant, Survey, Target, install, mutant_from_id, mutants_for, parse_target
from eqcheck.mutants.kinds import KINDS, Kind, commuting_shifts, fibre_permutation, kind_named, kinds_for

__all__ = [
    "Mutant", "Target", "Kind", "KINDS", "Signature", "Survey",
    "read_signature", "mutants_for", "mutant_from_id", "parse_target", "kind_named", "kinds_for",
    "fibre_permutation", "commuting_shifts", "install", "installed",
]


@contextmanager
def installed(mutant: Mutant | str) -> Iterator[object]:
    """Install ``mutant`` (a :class:`Mutant` or its id) for the duration of the block; yields the
    handle (``.stats``: calls mutated and skipped)."""
    handle = install(mutant)
    try:
        yield handle
    finally:
        handle.remove()
