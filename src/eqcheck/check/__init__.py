"""The check: ``f(rho_in(g) x) == rho_out(g) f(x)``, measured, judged and explained.

The front door is :mod:`eqcheck.check.api` (:func:`check_equivariance`, :func:`assert_equivariant`,
:func:`format_result`); the rooms behind it, lowest first:

- :mod:`~eqcheck.check.tolerance`: the tolerance policy (dtype, exact or approximate element);
- :mod:`~eqcheck.check.declarations`, :mod:`~eqcheck.check.elements`,
  :mod:`~eqcheck.check.measure`: which actions, which elements, the errors per element and field;
- :mod:`~eqcheck.check.settings`: :class:`CheckSettings`, the options every entry point takes;
- :mod:`~eqcheck.check.run`: the plan and the loop (no precision verdict, no recording);
- :mod:`~eqcheck.check.precision` (float32 vs float64) and :mod:`~eqcheck.check.message`
  (the words of a verdict).
"""

from eqcheck.check.api import *  # noqa: F403  (the front door's names, listed in its __all__)
from eqcheck.check.api import __all__
