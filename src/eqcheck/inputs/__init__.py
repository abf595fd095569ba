"""Exact-by-construction inputs: rotated copies that are sampled, not interpolated.

- :class:`BandLimitedField`: a random band-limited field inside the disc, evaluated on the
  rotated grid (:mod:`eqcheck.inputs.bandlimited`).
- :func:`check_rendered`: a check on any ``render(g) -> input`` scene, with exact output actions or
  an exact summary (:class:`AngularMoment`) of a spatial output (:mod:`eqcheck.inputs.scene`).
"""

from eqcheck.inputs.bandlimited import BandLimitedField, pixel_coordinates
from eqcheck.inputs.scene import AngularMoment, check_rendered, output_round_trip

__all__ = ["BandLimitedField", "pixel_coordinates", "AngularMoment", "check_rendered", "output_round_trip"]
