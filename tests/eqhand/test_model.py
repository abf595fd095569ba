"""EqHandModel end to end: M(rot_ccw(x, k 90deg)) == M(x) @ Rz(-k 90deg)^T (camera frame) in float32
and float64, the shifted-origin negative control, the 45-degree error measured, per-stage declared
representations, export, dtype handling and bad input."""

from __future__ import annotations

import copy
import io

import pytest
import torch
from model_standins import StandinDecoder, StandinProjection

from eqcheck import check_equivariance, compare_precision
from eqcheck.actions import FieldTypeAction, ImageRotation, ImageToMesh, PointsRotation, RepAction
from eqcheck.groups import C
from eqhand.model import EqHandModel, model_config
from eqhand.sizes import SIZES

G = C(8)
LAW = ImageToMesh(G)
TINY = dict(
    encoder_fields=2, latent_fields=2, projection_points=4, projection_hidden=4,
    decoder_hidden_vectors=4, decoder_hidden_tensors=1, decoder_layers=1,
)
TOL = {torch.float32: 1e-4, torch.float64: 1e-11}


def rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return ((a - b).norm() / b.norm()).item()


def end_to_end_errors(model, x: torch.Tensor, elements, law=LAW) -> dict[int, float]:
    with torch.no_grad():
        y = model(law.image.mask(x))
        return {g.index: rel(model(law.image(g, x)), law.points(g, y)) for g in elements}


@pytest.fixture(scope="module")
def model() -> EqHandModel:
    torch.manual_seed(0)
    return EqHandModel(model_config("small", **TINY)).eval()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_end_to_end_exact_at_c4_elements(model, dtype):
    m = copy.deepcopy(model).to(dtype)
    x = torch.rand(3, 3, 32, 32, dtype=dtype, generator=torch.Generator().manual_seed(1))
    errors = end_to_end_errors(m, x, [G.element(index=k) for k in (0, 2, 4, 6)])
    assert max(errors.values()) < TOL[dtype], errors


def test_eqcheck_end_to_end_passes_and_sees_rounding_only(model):
    x = torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(7))
    result = check_equivariance(model, x, LAW.image, LAW.points, elements=[0, 2, 4, 6], record=False)
    assert result.passed, result
    assert compare_precision(model, x, LAW.image, LAW.points, elements=[G.element(index=2)]).verdict == "rounding"


def test_negative_control_shifted_output_origin_fails(model):
    # The authors' normalisation n = (x + 16.87) / 67.14 - 0.5, undone as x = (n + 0.5) * 67.14 - 16.87
    # on an output that rotates about the origin, puts the rotation axis about 17 mm off: caught.
    class ShiftedOrigin(torch.nn.Module):
        def __init__(self, inner):
            super().__init__()
            self.inner = inner

        def forward(self, x):
            n = self.inner(x) / self.inner.camera_frame.scale
            return (n + 0.5) * 67.14 - 16.87

    x = torch.rand(3, 3, 32, 32, generator=torch.Generator().manual_seed(2))
    shifted = ShiftedOrigin(model)
    errors = end_to_end_errors(shifted, x, [G.element(index=k) for k in (0, 2, 4, 6)])
    assert errors[0] < 1e-6 and min(errors[k] for k in (2, 4, 6)) > 0.05, errors
    assert not check_equivariance(shifted, x, LAW.image, LAW.points, elements=[0, 2, 4, 6], record=False).passed


#: 45 degrees on exact inputs (a band-limited field rendered at the rotated pose, 64 px, kmax 0.05
#: cycles/px): the model with 2 encoder blocks (a 16x16 latent; 5 blocks leave 2x2, where 45
#: degrees means nothing), the encoder's output compared by its first angular moment (no
#: interpolation). Measured (float64, untrained, seed 3): correct 0.0146; fibres pair-swapped 1.38 (94x), x5
#: 1.94 (133x). The old check (bilinear blobs, bound 0.5) measured 0.26/0.21 correct and 0.28/0.22 for the
#: pair-swap, and passed both.
BOUND_45 = 0.1


def _encoder_moment_45(m, perm=None) -> float:
    from eqcheck.inputs import AngularMoment, BandLimitedField, check_rendered

    field = BandLimitedField.at_pixel_bandwidth(0.05, 64, batch=2, seed=3)
    fa = FieldTypeAction(m.encoder.out_type)
    idx = None if perm is None else torch.tensor([8 * f + j for f in range(m.encoder.out_type.size // 8) for j in perm])

    def fn(x):
        y = m.encoder(x).tensor
        return y if idx is None else y[:, idx]

    r = check_rendered(fn, lambda g: field.render(g, 64), fa, [1, 3], group=G, summary=AngularMoment(fa),
                       rtol=BOUND_45, record=False)
    return max(e.rel_norm for e in r.elements)


def test_45_degree_law_on_exact_inputs_kills_c4_exact_mutants():
    """At 45 degrees: the encoder within the bound on exact inputs, and every later stage exact
    (checked below for k = 1); a pair-swapped or x5 fibre, which every quarter-turn check passes,
    is caught here with >= 10x margin."""
    torch.manual_seed(3)
    m = EqHandModel(model_config("small", **dict(TINY, num_blocks=2))).eval().to(torch.float64)
    ok = _encoder_moment_45(m)
    for name, perm in (("pair-swap", [1, 0, 3, 2, 5, 4, 7, 6]), ("x5", [(5 * j) % 8 for j in range(8)])):
        bad = _encoder_moment_45(m, perm)
        print(f"model encoder at 45 degrees, exact inputs: correct {ok:.3g}, {name} {bad:.3g} ({bad / ok:.0f}x)")
        assert ok < BOUND_45 < bad and bad > 10 * ok, (name, ok, bad)
    assert ok > 1e-4, "off the grid: a rounding-level error means nothing was rotated"


def test_stages_declare_representations_that_chain(model):
    assert list(model.stages) == ["encoder", "vector_map", "projection", "decoder", "camera_frame"]
    e, v, p, d, f = (model.stages[k] for k in model.stages)
    assert e.out_type == v.in_type
    assert v.out_rep.dim == p.in_rep.dim == 2 * v.out_vectors
    assert p.out_rep.dim == d.in_rep.dim == 3 * model.config.projection_points
    assert d.out_rep.dim == f.in_rep.dim == 3 * 954 == f.out_rep.dim


@pytest.mark.parametrize("k", [1, 2, 3])
def test_each_stage_satisfies_its_declared_law(model, k):
    # A hand-made per-layer check from the declared reps alone; k = 1 (45 deg) is exact from the
    # vector map on (the encoder's latent action is a permutation of the fibre + any pixel map).
    g = G.element(index=k)
    m = copy.deepcopy(model).double()
    x = torch.rand(2, 3, 32, 32, dtype=torch.float64, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        z = m.encoder(x).tensor
        v = m.vector_map(z)
        p = m.projection(v)
        d = m.decoder(p)
        assert z.shape[-2:] == (1, 1)  # 32 px -> a 1x1 latent: the fibre action is the whole action
        law = [
            (m.vector_map, z, FieldTypeAction(m.vector_map.in_type, spatial=False), v,
             RepAction(m.vector_map.out_rep, shape=v.shape[1:], group=G)),
            (m.projection, v, RepAction(m.projection.in_rep, shape=v.shape[1:], group=G), p,
             RepAction(m.projection.out_rep, shape=p.shape[1:], group=G)),
            # 954 * V: emlp's dense rho would take minutes; the canonical embedding Rz(theta) is that rep.
            (m.decoder, p, RepAction(m.decoder.in_rep, shape=p.shape[1:], group=G), d, PointsRotation(G)),
            (m.camera_frame, d, PointsRotation(G), m.camera_frame(d),
             RepAction(m.camera_frame.out_rep, shape=d.shape[1:], group=G)),
        ]
        for stage, inp, act_in, out, act_out in law:
            gz = act_in(g, inp.reshape(inp.shape[0], -1) if inp.dim() == 4 else inp).reshape(inp.shape)
            assert rel(stage(gz), act_out(g, out)) < 1e-11, type(stage).__name__
        if k % 2 == 0:
            image = ImageRotation(G)
            assert rel(m.encoder(image(g, x)).tensor, FieldTypeAction(m.encoder.out_type)(g, z)) < 1e-12


def test_still_equivariant_after_optimiser_steps():
    torch.manual_seed(5)
    m = EqHandModel(model_config("small", **TINY))
    opt = torch.optim.Adam(m.parameters(), lr=1e-2)
    x = torch.rand(4, 3, 32, 32)
    for _ in range(3):
        opt.zero_grad()
        m(x).square().mean().backward()
        opt.step()
    errors = end_to_end_errors(m.eval(), x, [G.element(index=2), G.element(index=6)])
    assert max(errors.values()) < TOL[torch.float32], errors


def test_output_shape_units_and_export(model):
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        y = model(x)
        assert y.shape == (2, 954, 3) and y.dtype == torch.float32
        assert model.camera_frame.scale == model.config.output_scale_mm == 100.0
        exported = model.export()
        assert not exported.training and not any("escnn" in type(s).__module__ for s in exported.modules())
        assert torch.allclose(exported(x), y, atol=1e-4, rtol=1e-4)


def test_dtype_casts_and_injected_stages():
    torch.manual_seed(6)
    m = EqHandModel(model_config("small", **TINY), projection=StandinProjection(2, 4), decoder=StandinDecoder(4))
    m = copy.deepcopy(m.eval()).to(torch.float64)  # eval-mode deepcopy works (escnn's own would not)
    x = torch.rand(2, 3, 32, 32, dtype=torch.float64)
    errors = end_to_end_errors(m, x, [G.element(index=2)])
    assert m(x).dtype == torch.float64 and errors[2] < 1e-12
    assert EqHandModel(model_config("small", **TINY), projection=StandinProjection(2, 4), decoder=StandinDecoder(4))(
        torch.rand(1, 3, 32, 32)
    ).dtype == torch.float32


def test_sizes_and_bad_input(model):
    assert SIZES["paper"]["emlp"].encoder_fields == 8 and SIZES["small"]["emlp"].image_size == 64
    with pytest.raises(ValueError, match="unknown EqHandModel settings"):
        model_config("small", fields=3)
    with pytest.raises(ValueError, match="unknown model size"):
        model_config("huge")
    with pytest.raises(ValueError, match=r"expected \(B, 3, H, W\)"):
        model(torch.rand(1, 4, 32, 32))
    with pytest.raises(ValueError, match="divisible by 32"):
        model(torch.rand(1, 3, 40, 40))


def test_checkpoint_round_trip_with_weights_only(model):
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)
    fresh = EqHandModel(model_config("small", **TINY))  # train mode: escnn's buffers differ by mode
    fresh.load_state_dict(state)
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        assert torch.allclose(fresh.eval()(x), model(x), atol=1e-5, rtol=1e-5)


def test_stages_package_exports_the_five_stages():
    import eqhand.stages as stages

    assert sorted(stages.__all__) == ["CameraFrame", "Decoder", "Encoder", "Projection3D", "VectorMap"]
    assert all(isinstance(getattr(stages, n), type) for n in stages.__all__)
