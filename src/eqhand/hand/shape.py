"""Hand shape parameters and their sampling distribution.

A :class:`HandShape` scales the mean adult right hand (hand length, wrist crease to the middle
fingertip, 180 mm; palm width 84 mm). All fields are dimensionless factors around 1 except
``length_mm``:

* ``length_mm``: overall hand length; every length scales with it.
* ``palm_width`` / ``palm_thickness``: palm size across and front-to-back.
* ``finger_length[f]``: length of finger ``f`` (thumb..little) relative to the mean proportions.
* ``finger_width``: thickness of all fingers.
* ``palm_length``: wrist-to-knuckle (MCP) distance along the palm (1 in the default world, which
  :func:`sample_shape` leaves alone; the ``realcrops`` world draws it, :mod:`eqhand.data.synthetic`).

:func:`sample_shape` draws from the documented distribution (docs/DATA.md)::

    length_mm      ~ N(180, 9^2) clipped to [160, 200]
    palm_width     ~ N(1, 0.05^2) clipped to [0.88, 1.12]
    palm_thickness ~ N(1, 0.06^2) clipped to [0.85, 1.15]
    finger_length  ~ N(1, 0.04^2) each, clipped to [0.9, 1.1]
    finger_width   ~ N(1, 0.07^2) clipped to [0.85, 1.2]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ..errors import UsageError

MEAN_HAND_LENGTH_MM = 180.0


@dataclass(frozen=True)
class HandShape:
    """Shape factors of the procedural hand (see the module docstring)."""

    length_mm: float = MEAN_HAND_LENGTH_MM
    palm_width: float = 1.0
    palm_thickness: float = 1.0
    finger_length: tuple[float, float, float, float, float] = field(
        default=(1.0, 1.0, 1.0, 1.0, 1.0)
    )
    finger_width: float = 1.0
    palm_length: float = 1.0

    def __post_init__(self) -> None:
        if not 100.0 <= self.length_mm <= 260.0:
            raise UsageError(
                f"HandShape.length_mm={self.length_mm} is outside [100, 260] mm: "
                "an adult hand is about 160-200 mm long"
            )
        if len(self.finger_length) != 5:
            raise UsageError(
                f"HandShape.finger_length needs 5 factors (thumb..little), got {len(self.finger_length)}"
            )
        for name in ("palm_width", "palm_thickness", "finger_width", "palm_length"):
            v = getattr(self, name)
            if not 0.5 <= v <= 2.0:
                raise UsageError(f"HandShape.{name}={v} is outside [0.5, 2.0]")
        for v in self.finger_length:
            if not 0.5 <= v <= 2.0:
                raise UsageError(f"HandShape.finger_length factor {v} is outside [0.5, 2.0]")

    @property
    def scale(self) -> float:
        """Overall scale factor relative to the mean 180 mm hand."""
        return self.length_mm / MEAN_HAND_LENGTH_MM

    def as_array(self) -> np.ndarray:
        """The 9 numbers ``[length_mm, palm_width, palm_thickness, *finger_length, finger_width]``."""
        return np.array(
            [self.length_mm, self.palm_width, self.palm_thickness, *self.finger_length, self.finger_width],
            dtype=np.float64,
        )

    @classmethod
    def from_array(cls, a: np.ndarray) -> "HandShape":
        a = np.asarray(a, dtype=np.float64).reshape(-1)
        if a.shape != (9,):
            raise ValueError(f"HandShape.from_array expects 9 numbers, got shape {a.shape}")
        return cls(float(a[0]), float(a[1]), float(a[2]), tuple(float(x) for x in a[3:8]), float(a[8]))


def _clipped_normal(rng: np.random.Generator, mean: float, std: float, lo: float, hi: float, size=None):
    return np.clip(rng.normal(mean, std, size=size), lo, hi)


def sample_shape(rng: np.random.Generator) -> HandShape:
    """Draw one :class:`HandShape` from the documented distribution."""
    return HandShape(
        length_mm=float(_clipped_normal(rng, MEAN_HAND_LENGTH_MM, 9.0, 160.0, 200.0)),
        palm_width=float(_clipped_normal(rng, 1.0, 0.05, 0.88, 1.12)),
        palm_thickness=float(_clipped_normal(rng, 1.0, 0.06, 0.85, 1.15)),
        finger_length=tuple(float(x) for x in _clipped_normal(rng, 1.0, 0.04, 0.9, 1.1, size=5)),
        finger_width=float(_clipped_normal(rng, 1.0, 0.07, 0.85, 1.2)),
    )
