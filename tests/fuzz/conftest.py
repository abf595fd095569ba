"""The fuzzing pass over eqhand's loaders (issue 14): hypothesis feeds each loader damaged input and
the only allowed outcomes are a clean result or the project's own error type
(:class:`eqhand.errors.EqhandError`; for the eqcheck CLI, exit status 2) -- never an exception from
deep inside.

Two profiles: ``fast`` (the default, in ``make verify``: few derandomised examples per loader) and
``thorough`` (``make fuzz``, i.e. ``EQHAND_FUZZ=thorough``: many random examples).
"""
