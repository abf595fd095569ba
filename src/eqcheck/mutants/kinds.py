r"""The mutant kinds: small, deliberate breaks of ``f(rho_in(g) x) = rho_out(g) f(x)`` at one module.

Each kind replaces a module's output ``y`` by ``m(y)`` (or its input ``x`` by ``m(x)``), where
``m`` does **not** commute with the declared action, ``m(rho(g) y) != rho(g) m(y)`` for some
``g``. Many commute with a subgroup, and that is the point: a test suite that checks only the
quarter turns, or only rotations about z, cannot see them.

Regular fibres of C_N (``rho(k)``: cyclic shift of each field's N channels by k):

* ``fibre-pair-swap`` ``i -> i xor 1`` (N even): commutes with the even shifts (C_{N/2}, the
  quarter turns for C8), wrong at the odd multiples of 360/N degrees;
* ``fibre-reverse`` ``i -> -i`` (a reflection instead of a rotation): commutes with C2 only;
* ``fibre-x{m}`` ``i -> m i mod N`` (m coprime to N: a group automorphism, the frequency k read as
  m k): commutes with the shifts k where ``(m - 1) k = 0 mod N`` (x5 on C8: the quarter turns).

Vectors of SO(2) / C_N (``R(theta)`` on each trailing pair); the same on the (x, y) of points
whose z is a scalar (``points_z``):

* ``vector-bias``: ``v + b``, b fixed (half the vectors' RMS): breaks every non-identity element;
* ``vector-freq{m}``: ``r e^{i phi} -> r e^{i m phi}`` (the wrong frequency; m = -1 is
  ``vector-reflect``, a reflection instead of a rotation): commutes where ``(m - 1) theta = 0 mod
  2 pi``; on C_N the kinds with ``m = 1 mod N`` are equivalent mutants and are not generated;
* ``vector-tanh``: a component-wise nonlinearity ``s tanh(v / s)``: odd, so it commutes with the
  signed coordinate permutations, i.e. the quarter turns; wrong in between;
* ``vector-cubic``: a coordinate-dependent term ``v_x += 0.001 s (v_y / s)^3`` (s the RMS):
  commutes with the half turn only;
* ``scalar-from-x`` (points_z only): ``z += 0.5 x``, a "scalar" that follows the x axis.

Points of SO(3) (``Q`` on each trailing triple):

* ``point-bias`` (an origin shift); ``point-reflect-y`` (``y -> -y``; reverses the sense of
  rotations about z); ``point-reflect-z`` (``z -> -z``: commutes with every rotation about z);
  ``point-fixed-rz`` (``v -> Rz(30 deg) v``: commutes with rotations about z only);
  ``point-tanh`` (component-wise: commutes with the 24 axis quarter-turn rotations);
  ``point-cubic`` (``x += 0.001 s (y / s)^3``).

Images (the input of a module whose ``in_type`` is trivial fields on the plane; C_N rotates about
the image centre):

* ``image-shift``: the input rolled by one pixel along x (an origin shift): breaks every rotation;
* ``image-stride``: a stride-2 sampling on an even grid (every other pixel, repeated back to the
  size): the sampling lattice leaves the rotation centre, the quarter turns break;
* ``image-reflect``: the input mirrored left-right (a reflection instead of a rotation);
* ``image-cubic``: ``x + 0.001 s y^3`` (y the row coordinate in [-1, 1]);
* ``image-{plus,square,diamond}-{4px,8th}``: half the image replaced by a C4-symmetric,
  non-isotropic blur (:mod:`eqcheck.mutants.filters`) of radius 4 pixels or an eighth of the
  side: exact at the quarter turns, wrong at 45 degrees by a fourth-order term in ``|k| r``.

Regular fields on the plane (the output of a module whose ``out_type`` is regular fields: a
residual block, a nonlinearity inside one, the encoder):

* ``field-{plus,square,diamond}-{4px,8th}``: the same filters on every channel of the field's
  grid (so they commute with the fibre permutations): exact at the quarter turns, wrong at 45.

Constants (0.001, 0.5, 30 degrees) are scaled by the data's own RMS, so a mutant is as large
relative to the data at every stage; none is tuned to a suite.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from eqcheck.mutants.declared import Signature
from eqcheck.mutants.filters import SHAPES, anisotropic_filter, radius_for

__all__ = ["Kind", "KINDS", "kinds_for", "kind_named", "fibre_permutation", "commuting_shifts"]

CUBIC = 1e-3
BIAS = 0.5


@dataclass(frozen=True)
class Kind:
    """One mutant kind: ``name``, the ``side`` it mutates (``"output"``/``"input"``), the data
    ``kinds`` it applies to, and ``build(sig) -> (m, breaks)`` where ``m`` maps a tensor to its
    mutated copy and ``breaks`` says which group elements it breaks and why."""

    name: str
    side: str
    data: tuple[str, ...]
    what: str
    build: Callable[[Signature], tuple[Callable[[torch.Tensor], torch.Tensor], str]]
    applies: Callable[[Signature], bool] = lambda sig: True

    def applies_to(self, sig: Signature) -> bool:
        kind = sig.in_kind if self.side == "input" else sig.out_kind
        return kind in self.data and self.applies(sig)


def _rms(x: torch.Tensor) -> torch.Tensor:
    return x.detach().pow(2).mean().sqrt().clamp_min(torch.finfo(x.dtype).tiny)


# --- regular fibres --------------------------------------------------------------------------

def fibre_permutation(name: str, n: int) -> list[int]:
    """The channel permutation ``perm`` (``y'[i] = y[perm[i]]``) of a fibre kind on C_n."""
    if name == "fibre-pair-swap":
        return [i ^ 1 for i in range(n)]
    if name == "fibre-reverse":
        return [(-i) % n for i in range(n)]
    m = int(name.removeprefix("fibre-x"))
    return [(m * i) % n for i in range(n)]


def commuting_shifts(perm: list[int]) -> list[int]:
    """The shifts k with ``P S^k = S^k P`` (S the cyclic shift): where the permutation is exact."""
    n = len(perm)
    return [k for k in range(n) if all(perm[(i + k) % n] == (perm[i] + k) % n for i in range(n))]


def _degrees(ks: list[int], n: int) -> str:
    return ", ".join(f"{360 * k / n:g}" for k in ks)


def _fibre(name: str) -> Kind:
    def build(sig: Signature):
        n = sig.order
        perm = fibre_permutation(name, n)
        ok = commuting_shifts(perm)
        bad = [k for k in range(n) if k not in ok]
        index = torch.tensor(perm)

        def m(y: torch.Tensor) -> torch.Tensor:
            b, c = y.shape[:2]
            z = y.reshape(b, c // n, n, *y.shape[2:])
            return z.index_select(2, index.to(y.device)).reshape(y.shape)

        breaks = (f"permutes each regular fibre by {perm}: commutes with the shifts {ok} (C{len(ok)}: "
                  f"{_degrees(ok, n)} deg, still exact there), breaks {_degrees(bad, n)} deg")
        return m, breaks

    def applies(sig: Signature) -> bool:
        n = sig.order
        if not n or n < 3:
            return False
        if name == "fibre-pair-swap":
            return n % 2 == 0
        if name.startswith("fibre-x"):
            k = int(name.removeprefix("fibre-x"))
            return k < n - 1 and math.gcd(k, n) == 1
        return True

    what = {"fibre-pair-swap": "fibre channels swapped in pairs", "fibre-reverse": "fibre reversed (a reflection)"}
    return Kind(name, "output", ("regular",), what.get(name, f"fibre automorphism x{name[7:]} (wrong frequency)"),
                build, applies)


# --- vectors (and the x, y of points_z) ------------------------------------------------------

def _on_xy(f: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> Callable[[torch.Tensor], torch.Tensor]:
    """Apply ``f(xy, s)`` to the first two trailing components; z (if any) is kept."""

    def m(y: torch.Tensor) -> torch.Tensor:
        xy = y[..., :2]
        out = f(xy, _rms(xy))
        return out if y.shape[-1] == 2 else torch.cat([out, y[..., 2:]], dim=-1)

    return m


def _subgroup_of_angle_map(sig: Signature, commutes: Callable[[float], bool]) -> str:
    if sig.order:
        ok = [k for k in range(sig.order) if commutes(2 * math.pi * k / sig.order)]
        bad = [k for k in range(sig.order) if k not in ok]
        return f"exact at {_degrees(ok, sig.order)} deg, breaks {_degrees(bad, sig.order)} deg"
    return ""


def _bias(sig: Signature):
    def f(xy, s):
        return xy + BIAS * s * torch.tensor([0.6, -0.8], dtype=xy.dtype, device=xy.device)

    return _on_xy(f), "adds a fixed vector: R(theta) b != b for every theta != 0, so every rotation breaks"


def _freq(m_: int) -> Callable[[Signature], tuple]:
    def build(sig: Signature):
        def f(xy, s):
            r = xy.norm(dim=-1, keepdim=True)
            phi = torch.atan2(xy[..., 1:2], xy[..., 0:1]) * m_
            return torch.cat([r * phi.cos(), r * phi.sin()], dim=-1)

        def commutes(theta: float) -> bool:
            return abs(math.remainder((m_ - 1) * theta, 2 * math.pi)) < 1e-9

        detail = _subgroup_of_angle_map(sig, commutes) or (
            f"exact only where {m_ - 1} theta is a multiple of 360 deg" if m_ != 1 else "")
        return _on_xy(f), f"turns each vector to frequency {m_} (r e^(i phi) -> r e^(i {m_} phi)): {detail}"

    return build


def _tanh(sig: Signature):
    def f(xy, s):
        return s * torch.tanh(xy / s)

    detail = _subgroup_of_angle_map(sig, lambda t: abs(math.remainder(t, math.pi / 2)) < 1e-9) or (
        "exact at multiples of 90 deg, breaks every other angle")
    return _on_xy(f), f"component-wise s tanh(v / s): odd, so it commutes with the quarter turns only; {detail}"


def _cubic(sig: Signature):
    def f(xy, s):
        return torch.cat([xy[..., :1] + CUBIC * s * (xy[..., 1:2] / s) ** 3, xy[..., 1:2]], dim=-1)

    return _on_xy(f), f"v_x += {CUBIC:g} s (v_y / s)^3: a coordinate-dependent term, exact at 0 and 180 deg only"


def _scalar_from_x(sig: Signature):
    def m(y: torch.Tensor) -> torch.Tensor:
        return torch.cat([y[..., :2], y[..., 2:3] + 0.5 * y[..., 0:1]], dim=-1)

    return m, "z += 0.5 x: the invariant component follows the x axis, so every rotation breaks it"


# --- points of SO(3) -------------------------------------------------------------------------

def _scaled(vec: tuple[float, float, float]):
    def build(sig: Signature):
        def m(y: torch.Tensor) -> torch.Tensor:
            return y * torch.tensor(vec, dtype=y.dtype, device=y.device)

        if vec == (1.0, -1.0, 1.0):
            why = "y -> -y (a reflection): reverses the sense of rotations about z; exact at 0 and 180 deg about z"
        else:
            why = "z -> -z (a reflection): commutes with every rotation about z, breaks rotations about x and y"
        return m, why

    return build


def _point_bias(sig: Signature):
    def m(y: torch.Tensor) -> torch.Tensor:
        d = torch.tensor([0.48, -0.6, 0.64], dtype=y.dtype, device=y.device)
        return y + BIAS * _rms(y) * d

    return m, "adds a fixed point (an origin shift): Q b != b for every rotation whose axis is not b"


def _fixed_rz(sig: Signature):
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)

    def m(y: torch.Tensor) -> torch.Tensor:
        r = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=y.dtype, device=y.device)
        return y @ r.T

    return m, "v -> Rz(30 deg) v: commutes with every rotation about z, breaks rotations about other axes"


def _point_tanh(sig: Signature):
    def m(y: torch.Tensor) -> torch.Tensor:
        s = _rms(y)
        return s * torch.tanh(y / s)

    return m, "component-wise s tanh(v / s): commutes with the 24 axis quarter-turn rotations, breaks generic rotations"


def _point_cubic(sig: Signature):
    def m(y: torch.Tensor) -> torch.Tensor:
        s = _rms(y)
        return torch.cat([y[..., :1] + CUBIC * s * (y[..., 1:2] / s) ** 3, y[..., 1:]], dim=-1)

    return m, f"x += {CUBIC:g} s (y / s)^3: a coordinate-dependent term; breaks the quarter turns about z and generic rotations"


# --- images (module input) -------------------------------------------------------------------

def _image_shift(sig: Signature):
    def m(x: torch.Tensor) -> torch.Tensor:
        return torch.roll(x, shifts=1, dims=-1)

    return m, "the image moved by one pixel: the rotation centre is off the grid's centre, every rotation breaks"


def _image_stride(sig: Signature):
    def m(x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        if h % 2 or w % 2:
            raise _NotHere(f"image-stride needs an even grid, got {h}x{w}")
        return x[..., ::2, ::2].repeat_interleave(2, dim=-2).repeat_interleave(2, dim=-1)

    return m, "stride-2 sampling on an even grid: pixels 0, 2, 4, ... map to odd ones under a quarter turn, so C4 breaks"


def _image_reflect(sig: Signature):
    def m(x: torch.Tensor) -> torch.Tensor:
        return torch.flip(x, dims=(-1,))

    return m, "the image mirrored (a reflection instead of a rotation): flip(R x) = R^-1 flip(x), exact at 0 and 180 deg only"


def _image_cubic(sig: Signature):
    def m(x: torch.Tensor) -> torch.Tensor:
        h = x.shape[-2]
        y = torch.linspace(-1.0, 1.0, h, dtype=x.dtype, device=x.device).view(h, 1)
        return x + CUBIC * _rms(x) * y**3

    return m, f"x + {CUBIC:g} s y^3 (y the row coordinate): a coordinate-dependent term, exact at 0 and 180 deg only"


def _filter(shape: str, scale: str) -> Callable[[Signature], tuple]:
    size = "4 px" if scale == "fixed" else "an eighth of the side"

    def build(sig: Signature):
        def m(x: torch.Tensor) -> torch.Tensor:
            if x.dim() < 3 or x.shape[-1] != x.shape[-2]:
                raise _NotHere(f"an anisotropic filter needs a square grid (..., n, n), got {tuple(x.shape)}")
            return anisotropic_filter(x, shape, radius_for(scale, x.shape[-1]))

        return m, (f"half the data replaced by a {shape}-shaped blur of radius {size}: the stencil is mapped onto "
                   f"itself by the quarter turns (exact at 0, 90, 180, 270 deg), not isotropic (its gain along "
                   f"the axes and the diagonals differs at fourth order in |k| r), so it breaks 45 deg")

    return build


def _filter_kinds() -> tuple[Kind, ...]:
    out = []
    for side, prefix, data, where in (("input", "image", ("image",), "image"), ("output", "field", ("regular",), "field")):
        for shape in SHAPES:
            for scale, tag in (("fixed", "4px"), ("relative", "8th")):
                size = "4 px" if scale == "fixed" else "side/8"
                out.append(Kind(f"{prefix}-{shape}-{tag}", side, data, f"{shape} blur ({size}) mixed into the {where}",
                                _filter(shape, scale)))
    return tuple(out)


class _NotHere(Exception):
    """A mutant that cannot act on this particular call (e.g. image-stride on an odd grid)."""


def _cyclic_m(m_: int) -> Callable[[Signature], bool]:
    return lambda sig: not (sig.order and (m_ - 1) % sig.order == 0)


_V = ("vectors", "points_z")
_P = ("points3",)
KINDS: tuple[Kind, ...] = (
    _fibre("fibre-pair-swap"),
    _fibre("fibre-reverse"),
    _fibre("fibre-x3"),
    _fibre("fibre-x5"),
    Kind("vector-bias", "output", _V, "bias on vector features", _bias),
    Kind("vector-reflect", "output", _V, "vectors reflected (frequency -1)", _freq(-1), _cyclic_m(-1)),
    Kind("vector-freq3", "output", _V, "wrong frequency 3", _freq(3), _cyclic_m(3)),
    Kind("vector-freq5", "output", _V, "wrong frequency 5", _freq(5), _cyclic_m(5)),
    Kind("vector-freq9", "output", _V, "wrong frequency 9 (= 1 on C8)", _freq(9), _cyclic_m(9)),
    Kind("vector-tanh", "output", _V, "component-wise nonlinearity on vectors", _tanh),
    Kind("vector-cubic", "output", _V, "coordinate-dependent term", _cubic),
    Kind("scalar-from-x", "output", ("points_z",), "invariant coordinate depends on x", _scalar_from_x),
    Kind("point-bias", "output", _P, "origin shift", _point_bias),
    Kind("point-reflect-y", "output", _P, "reflection y -> -y", _scaled((1.0, -1.0, 1.0))),
    Kind("point-reflect-z", "output", _P, "reflection z -> -z", _scaled((1.0, 1.0, -1.0))),
    Kind("point-fixed-rz", "output", _P, "fixed rotation about z", _fixed_rz),
    Kind("point-tanh", "output", _P, "component-wise nonlinearity on points", _point_tanh),
    Kind("point-cubic", "output", _P, "coordinate-dependent term", _point_cubic),
    Kind("image-shift", "input", ("image",), "origin shift (one pixel)", _image_shift),
    Kind("image-stride", "input", ("image",), "stride 2 on an even grid", _image_stride),
    Kind("image-reflect", "input", ("image",), "reflection instead of rotation", _image_reflect),
    Kind("image-cubic", "input", ("image",), "coordinate-dependent term", _image_cubic),
    *_filter_kinds(),
)
_BY_NAME = {k.name: k for k in KINDS}


def kind_named(name: str) -> Kind:
    """The kind called ``name``; ``ValueError`` naming the known kinds otherwise."""
    if name not in _BY_NAME:
        raise ValueError(f"unknown mutant kind {name!r}; known kinds: {', '.join(_BY_NAME)}")
    return _BY_NAME[name]


def kinds_for(sig: Signature, only: list[str] | None = None) -> list[Kind]:
    """The kinds that apply to a module of signature ``sig`` (those named in ``only``, if given)."""
    if only is not None:
        for n in only:
            kind_named(n)  # unknown names are an error, not an empty list
    return [k for k in KINDS if k.applies_to(sig) and (only is None or k.name in only)]
