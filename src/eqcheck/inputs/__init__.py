"""Exact-by-construction inputs: rotated copies that are sampled, not interpolated.

- :class:`BandLimitedField`: a random band-limited field inside the disc, evaluated on the
  rotated grid (:mod:`eqcheck.inputs.bandlimited`).
- :func:`check_rendered`: a check on any ``render(g) -> input`` scene, with exact output actions or
  an exact summary (:class:`AngularMoment`) of a spatial output (:mod:`eqcheck.inputs.scene`,
  summaries in :mod:`eqcheck.inputs.summaries`).
- :func:`check_refined`: the check over a refinement ladder, each off-grid element judged by the
  slope of its error (:mod:`eqcheck.inputs.refinement`).
"""

from eqcheck.inputs.bandlimited import BandLimitedField, pixel_coordinates
from eqcheck.inputs.refinement import check_refined, refinement_verdict
from eqcheck.inputs.scene import AngularMoment, check_rendered, output_round_trip

__all__ = ["BandLimitedField", "pixel_coordinates", "AngularMoment", "check_rendered", "output_round_trip",
           "check_refined", "refinement_verdict"]
