"""Plumbing shared by both packages: running a module safely (:mod:`~eqcheck.util.runtime`),
trees of tensors (:mod:`~eqcheck.util.trees`) and whole-file atomic writes
(:mod:`~eqcheck.util.atomic`). Nothing here knows a group or an action."""
