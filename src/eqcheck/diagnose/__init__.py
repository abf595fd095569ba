"""Where equivariance breaks: per-layer blame and the Lie derivative.

- :mod:`~eqcheck.diagnose.blame`: :func:`trace_equivariance`, the first layer whose own check fails;
- :mod:`~eqcheck.diagnose.lie`: :func:`lie_derivative` and :func:`lie_derivative_layers`, the
  derivative of the equivariance error at the identity (Gruver et al. 2023).
"""

from eqcheck.diagnose.blame import trace_equivariance
from eqcheck.diagnose.lie import lie_derivative, lie_derivative_layers

__all__ = ["trace_equivariance", "lie_derivative", "lie_derivative_layers"]
