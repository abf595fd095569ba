"""Each mutant kind breaks exactly the group elements it says it breaks (measured, not assumed)."""

from __future__ import annotations

import math

import pytest
import torch

from eqcheck.groups import C, SO3
from eqcheck.mutants import KINDS, Signature, commuting_shifts, fibre_permutation, kind_named, kinds_for
from eqcheck.representations import regular

REG = Signature(None, "regular", "C8", 8, "toy")
VEC8 = Signature(None, "vectors", "C8", 8, "toy")
VEC_SO2 = Signature(None, "vectors", "SO(2)", None, "toy")
PTS_Z = Signature(None, "points_z", "SO(2)", None, "toy")
PTS3 = Signature(None, "points3", "SO(3)", None, "toy")
IMAGE = Signature("image", None, "C8", 8, "toy")


@pytest.mark.parametrize("name, exact", [
    ("fibre-pair-swap", [0, 2, 4, 6]),  # C4-exact: wrong only at the odd multiples of 45 degrees
    ("fibre-x5", [0, 2, 4, 6]),
    ("fibre-x3", [0, 4]),
    ("fibre-reverse", [0, 4]),
])
def test_fibre_permutations_commute_with_the_stated_subgroup(name, exact):
    perm = fibre_permutation(name, 8)
    assert sorted(perm) == list(range(8))
    assert commuting_shifts(perm) == exact
    m, breaks = kind_named(name).build(REG)
    rho = regular(C(8))
    y = torch.randn(3, 2 * 8, 4, 4, dtype=torch.float64)
    for k in range(8):
        r = torch.block_diag(rho(C(8).element(index=k)), rho(C(8).element(index=k)))
        gy = torch.einsum("ij,bjhw->bihw", r, y)
        err = float((m(gy) - torch.einsum("ij,bjhw->bihw", r, m(y))).abs().max())
        assert (err < 1e-12) == (k in exact), (name, k, err)
    assert "45" in breaks


def _rot2(theta: float) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def _vector_error(name: str, sig: Signature, theta: float) -> float:
    m, _ = kind_named(name).build(sig)
    v = torch.randn(4, 5, 3 if sig.out_kind == "points_z" else 2, dtype=torch.float64,
                    generator=torch.Generator().manual_seed(0))
    r = torch.eye(v.shape[-1], dtype=torch.float64)
    r[:2, :2] = _rot2(theta)
    return float((m(v @ r.T) - m(v) @ r.T).abs().max())


@pytest.mark.parametrize("name, exact_deg, broken_deg", [
    ("vector-freq5", [90, 180, 270], [45, 135]),
    ("vector-freq3", [180], [45, 90]),
    ("vector-reflect", [180], [45, 90]),
    ("vector-tanh", [90, 180, 270], [45, 135]),
    ("vector-cubic", [180], [45, 90]),
    ("vector-bias", [], [45, 90, 180]),
])
def test_vector_kinds_break_where_they_say(name, exact_deg, broken_deg):
    for d in exact_deg:
        assert _vector_error(name, VEC8, math.radians(d)) < 1e-12, (name, d)
    for d in broken_deg:
        assert _vector_error(name, VEC8, math.radians(d)) > 1e-6, (name, d)


def test_frequency_nine_is_c8_exact_so_it_is_only_generated_for_so2():
    assert _vector_error("vector-freq9", VEC_SO2, math.radians(45)) < 1e-12
    assert _vector_error("vector-freq9", VEC_SO2, 0.3) > 1e-3
    names = [k.name for k in kinds_for(VEC8)]
    assert "vector-freq9" not in names and "vector-freq5" in names
    assert "vector-freq9" in [k.name for k in kinds_for(VEC_SO2)]


def test_scalar_from_x_breaks_the_invariant_coordinate_only_on_points_z():
    assert _vector_error("scalar-from-x", PTS_Z, 0.7) > 1e-3
    assert "scalar-from-x" not in [k.name for k in kinds_for(VEC_SO2)]


def _point_error(name: str, q: torch.Tensor) -> float:
    m, _ = kind_named(name).build(PTS3)
    v = torch.randn(2, 7, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    return float((m(v @ q.T) - m(v) @ q.T).abs().max())


@pytest.mark.parametrize("name, z_exact, quarter_exact", [
    ("point-fixed-rz", True, False),   # about z only
    ("point-reflect-z", True, False),
    ("point-reflect-y", False, False),
    ("point-tanh", False, True),       # the 24 axis quarter turns, not 0.9 rad about z
    ("point-cubic", False, False),
    ("point-bias", False, False),
])
def test_point_kinds_commute_with_the_stated_rotations(name, z_exact, quarter_exact):
    so3 = SO3()
    rz = so3.element(axis=(0.0, 0.0, 1.0), radians=0.9).matrix.to(torch.float64)
    rx90 = so3.element(axis=(1.0, 0.0, 0.0), radians=math.pi / 2).matrix.to(torch.float64)
    generic = so3.sample(1, generator=3)[0].matrix.to(torch.float64)
    assert (_point_error(name, rz) < 1e-12) == z_exact, name
    assert (_point_error(name, rx90) < 1e-12) == quarter_exact, name
    assert _point_error(name, generic) > 1e-6, name


def test_image_kinds_and_applicability():
    img = torch.rand(1, 3, 8, 8, dtype=torch.float64)
    for name in ("image-shift", "image-stride", "image-reflect", "image-cubic"):
        m, _ = kind_named(name).build(IMAGE)
        out = m(img)
        assert out.shape == img.shape and not torch.equal(out, img), name
        rot = torch.rot90(img, 1, dims=(-2, -1))
        assert float((m(rot) - torch.rot90(m(img), 1, dims=(-2, -1))).abs().max()) > 1e-6, name
    filters = {f"image-{s}-{r}" for s in ("plus", "square", "diamond") for r in ("4px", "8th")}
    assert {k.name for k in kinds_for(IMAGE)} == {"image-shift", "image-stride", "image-reflect", "image-cubic"} | filters
    assert {k.side for k in KINDS} == {"input", "output"}
    fields = {f"field-{s}-{r}" for s in ("plus", "square", "diamond") for r in ("4px", "8th")}
    assert fields <= {k.name for k in kinds_for(REG)}


def _turn(x: torch.Tensor, k: int = 1) -> torch.Tensor:
    return torch.rot90(x, k, dims=(-2, -1))


@pytest.mark.parametrize("name", [f"{side}-{s}-{r}" for side in ("image", "field") for s in ("plus", "square", "diamond")
                                  for r in ("4px", "8th")])
def test_filter_kinds_are_exact_at_quarter_turns_and_wrong_at_45_degrees(name):
    """Measured on a plane wave along x and the same wave along the diagonal (45 degrees): the
    filter gains differ, while a quarter turn of any input commutes with the filter to rounding."""
    import math

    sig = IMAGE if name.startswith("image") else REG
    m, breaks = kind_named(name).build(sig)
    x = torch.rand(2, 16, 33, 33, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    for k in (1, 2, 3):
        assert float((m(_turn(x, k)) - _turn(m(x), k)).abs().max()) < 1e-14, (name, k)
    i = torch.arange(33, dtype=torch.float64) - 16
    I, J = torch.meshgrid(i, i, indexing="ij")
    f = 0.08  # cycles per pixel: |k| r = 0.32 (4 px) / 0.33 (33 px / 8)
    axis = torch.cos(2 * math.pi * f * J)[None, None]
    diag = torch.cos(2 * math.pi * f * (I + J) / math.sqrt(2))[None, None]
    centre = (slice(None), slice(None), slice(12, 21), slice(12, 21))  # away from the zero padding
    gain = lambda w: float((m(w)[centre] * w[centre]).sum() / (w[centre] ** 2).sum())  # noqa: E731
    assert abs(gain(axis) - gain(diag)) > 5e-3, (name, gain(axis), gain(diag))
    assert "45 deg" in breaks and "quarter turns" in breaks


def test_unknown_kind_names_the_known_ones():
    with pytest.raises(ValueError, match="known kinds: fibre-pair-swap"):
        kind_named("fibre-swap")
    with pytest.raises(ValueError, match="unknown mutant kind"):
        kinds_for(REG, ["nope"])
