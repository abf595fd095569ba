"""eqcheck: prove or refute the equivariance of a network.

``f(rho_in(g) x) == rho_out(g) f(x)`` for every group element ``g``: eqcheck measures both sides,
tells exact group elements (pixel permutations) from approximate ones (interpolated rotations),
rounding from breakage (float32 vs float64), and names the first layer that breaks.
"""

__version__ = "0.1.0"
