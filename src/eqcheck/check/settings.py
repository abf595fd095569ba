"""The options of a check, in one validated object: :class:`CheckSettings`, and its report labels,
:class:`Labels`.

After hypothesis's ``settings``: a frozen value, checked when it is built (a bad option raises
:class:`~eqcheck.errors.InvalidArgument` naming it, its value and what is allowed), passed whole
to :func:`eqcheck.check_equivariance` (``settings=``), and changed by copying
(:meth:`CheckSettings.replace`). The keyword arguments of ``check_equivariance`` are folded into
it, so ``check_equivariance(f, x, a, b, rtol=1e-5)`` and
``check_equivariance(f, x, a, b, settings=CheckSettings(rtol=1e-5))`` are the same check. Every
entry point of the pipeline (``check_equivariance``, ``trace_equivariance``, ``lie_derivative``,
``lie_derivative_layers``, ``check_rendered``, ``check_refined``) takes ``settings=``.

The labels a report shows (``name``, ``model``, ``stage``) are their own small value,
:class:`Labels`, held in ``settings.labels``; ``CheckSettings(model="EMLP")`` still works and
``settings.model`` reads ``settings.labels.model``. ``model`` is always a label, never a module.

>>> s = CheckSettings(mode="train", stochastic="seeded")
>>> s.replace(seed=3).seed, s.seed
(3, None)
>>> CheckSettings(mode="training")
Traceback (most recent call last):
...
eqcheck.errors.InvalidArgument: mode must be one of ['eval', 'train', 'as_is'], got mode='training'
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Any

from eqcheck.errors import InvalidArgument, check_finite_float, check_int, check_one_of, check_positive_int, check_type
from eqcheck.results.checks import STATUSES
from eqcheck.util.runtime import MODES
from eqcheck.check.tolerance import dtype_name, machine_epsilon

__all__ = ["CheckSettings", "Labels", "STOCHASTIC", "MODES", "OPTION_NAMES", "LABEL_NAMES"]

#: How train-mode dropout is handled: reported ``untested``, or every call reseeded identically.
STOCHASTIC = ("untested", "seeded")

#: The fields of :class:`Labels`, also accepted as options of :class:`CheckSettings`.
LABEL_NAMES = ("name", "model", "stage")


@dataclasses.dataclass(frozen=True)
class Labels:
    """What a report calls a check: ``name`` (the check's own title), ``model`` (the model's label,
    e.g. ``"EMLP"``: a string, never the module) and ``stage`` (e.g. ``"encoder"``). None: a name
    made from the function and the actions; no model or stage column."""

    name: str | None = None
    model: str | None = None
    stage: str | None = None

    def __post_init__(self) -> None:
        for k in LABEL_NAMES:
            if getattr(self, k) is not None:
                check_type(getattr(self, k), str, k)

    def replace(self, **changes: Any) -> "Labels":
        """A copy with ``changes`` (``None`` values are ignored: they keep the current label)."""
        changes = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **changes) if changes else self


@dataclasses.dataclass(frozen=True)
class CheckSettings:
    """How a check runs and is labelled. Every field has a default; ``None`` means "the session
    default or the data's own" where said.

    **Arguments:**

    - ``dtype``: run in this floating dtype (``torch.float64``, ``"float32"``; kept as its name).
      None: the plugin's ``--eqcheck-dtype`` if set, else the inputs' dtype.
    - ``atol``, ``rtol``: tolerance of exact elements; ``approx_atol``, ``approx_rtol``: of
      approximate ones (None: the defaults of :mod:`eqcheck.check.tolerance`, relative to the output's
      scale with no absolute floor). Finite and >= 0.
    - ``n_samples``: Haar samples of a continuous group (>= 0); ``seed``: their seed (None: the
      session's, ``--eqcheck-seed``).
    - ``mode``: ``"eval"``, ``"train"`` or ``"as_is"``.
    - ``orbit_batch``: None (orbit batches when batch statistics need them and the group is
      finite), True or False.
    - ``stochastic``: ``"untested"`` or ``"seeded"``.
    - ``precision``: also run in float32 and float64 and attach the rounding/structural verdict.
    - ``labels``: the report labels (:class:`Labels`); ``name=``, ``model=``, ``stage=`` given
      here set its fields (and ``settings.name`` etc. read them). ``expected``: the status the caller
      expects (one of ``STATUSES``); ``record``: send the result to the active recorder.
    """

    dtype: Any = None
    atol: float | None = None
    rtol: float | None = None
    approx_atol: float | None = None
    approx_rtol: float | None = None
    n_samples: int = 8
    seed: int | None = None
    mode: str = "eval"
    orbit_batch: bool | None = None
    stochastic: str = "untested"
    precision: bool = False
    labels: Labels = Labels()
    expected: str | None = None
    record: bool = True
    name: dataclasses.InitVar[str | None] = None
    model: dataclasses.InitVar[str | None] = None
    stage: dataclasses.InitVar[str | None] = None

    def __post_init__(self, name: str | None, model: str | None, stage: str | None) -> None:
        set_ = object.__setattr__  # frozen: normalise in place once, at construction
        if not isinstance(self.labels, Labels):
            raise InvalidArgument(f"labels must be an eqcheck Labels(name=, model=, stage=), got {self.labels!r} "
                                  f"of type {type(self.labels).__name__}")
        set_(self, "labels", self.labels.replace(name=name, model=model, stage=stage))
        if self.dtype is not None:
            name = dtype_name(self.dtype)
            try:
                machine_epsilon(name)
            except InvalidArgument:
                raise InvalidArgument(
                    f"dtype must be a floating-point dtype (float16, bfloat16, float32, float64) or None, "
                    f"got dtype={self.dtype!r}"
                ) from None
            set_(self, "dtype", name)
        for k in ("atol", "rtol", "approx_atol", "approx_rtol"):
            v = getattr(self, k)
            if v is not None:
                v = check_finite_float(v, k)
                if v < 0:
                    raise InvalidArgument(f"{k} must be >= 0, got {k}={v}")
                set_(self, k, v)
        set_(self, "n_samples", check_positive_int(self.n_samples, "n_samples", minimum=0))
        if self.seed is not None:
            set_(self, "seed", check_int(self.seed, "seed"))
        check_one_of(self.mode, MODES, "mode")
        if self.orbit_batch not in (None, True, False):
            raise InvalidArgument(f"orbit_batch must be None, True or False, got orbit_batch={self.orbit_batch!r}")
        check_one_of(self.stochastic, STOCHASTIC, "stochastic")
        for k in ("precision", "record"):
            check_type(getattr(self, k), bool, k)
        if self.expected is not None:
            check_one_of(self.expected, STATUSES, "expected")

    def replace(self, **changes: Any) -> "CheckSettings":
        """A copy with ``changes`` (validated like the constructor; unknown names are refused)."""
        _check_names(changes)
        return dataclasses.replace(self, **changes)

    @classmethod
    def build(cls, settings: "CheckSettings | None" = None, **options: Any) -> "CheckSettings":
        """``settings`` (or the defaults) with the keyword ``options`` folded in: the bridge from
        :func:`eqcheck.check_equivariance`'s keyword arguments."""
        if settings is None:
            _check_names(options)
            return cls(**options)
        if not isinstance(settings, CheckSettings):
            raise InvalidArgument(
                f"settings must be a CheckSettings, got {settings!r} of type {type(settings).__name__}"
            )
        return settings.replace(**options) if options else settings

    def tolerance_overrides(self, exact: bool) -> dict[str, float | None]:
        """``{"atol", "rtol"}`` for :func:`eqcheck.check.tolerance.tolerance_for` (exact or approximate)."""
        if exact:
            return {"atol": self.atol, "rtol": self.rtol}
        return {"atol": self.approx_atol, "rtol": self.approx_rtol}


# The labels read through the settings (the InitVars of the same names set them).
CheckSettings.name = property(lambda self: self.labels.name, doc="``labels.name``")  # type: ignore[assignment]
CheckSettings.model = property(lambda self: self.labels.model, doc="``labels.model``")  # type: ignore[assignment]
CheckSettings.stage = property(lambda self: self.labels.stage, doc="``labels.stage``")  # type: ignore[assignment]

#: The option names :class:`CheckSettings` accepts.
OPTION_NAMES = tuple(f.name for f in dataclasses.fields(CheckSettings)) + LABEL_NAMES


def _check_names(options: dict[str, Any]) -> None:
    for k in options:
        if k not in OPTION_NAMES:
            close = difflib.get_close_matches(k, OPTION_NAMES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InvalidArgument(
                f"unknown check option {k!r}{hint} Known options: {', '.join(OPTION_NAMES)}"
            )
