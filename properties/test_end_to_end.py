"""End to end: rotating the image rotates the predicted mesh about the camera axis.

``M(rot_ccw(x, k * 90 deg)) == M(x) Rz(-k * 90 deg)^T`` in the camera frame (x right, y down, z
forward; docs/CONVENTIONS.md and the renderer's own convention test), exact for the C4 elements,
approximate for the odd multiples of 45 degrees. The MLP and GNN baselines are measured with the
same checks and must fail them: that shows the checks discriminate.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import C, SO2, ImageToMesh
from eqcheck.results.recorder import record_entry
from eqcheck.strategies import exact_elements
from eqhand.data.rotated import rz_camera

pytestmark = pytest.mark.equivariance

C8 = C(8)
LAW = ImageToMesh(C8)

#: The end-to-end checks on exact inputs draw eqhand's hand at the rotated pose (properties/
#: conftest.py render_hand: mesh, lights and background turned by Rz(-theta), then rasterised), and
#: the mesh output rotates exactly, so the harness adds no error on either side: the residual is
#: the model's own. Measured (untrained SHALLOW EMLP, 2 blocks, max pooling, float64, 128 px,
#: test_end_to_end_45_degrees_on_several_hands_is_measured): 45-degree error on hands 0-3
#: 0.133 / 0.688 / 0.452 / 1.26; encoder fibres pair-swapped 0.491 / 0.516 / 0.418 / 1.13; x5
#: 2.75 / 1.99 / 0.804 / 0.99; hand 0 at 256 px 0.149 (no refinement trend). So end to end, on an
#: untrained model, 45 degrees cannot tell a correct model from a C4-exact broken one, and no
#: bound is asserted there (one that passed every hand would pass the mutants and the MLP too).
#: Why: the vector map reads the frequency-1 part of the spatially pooled latent, 1-8 % of its
#: norm in an untrained encoder, so the pooled latent's 2-5 % discretisation error becomes O(1)
#: in the vectors. The 45-degree defects are caught with a 10x+ margin at the encoder
#: (properties/test_encoder.py, angular moment on exact inputs), and every later stage is checked
#: exactly at all eight C8 elements, which together give the end-to-end law at 45 degrees to the
#: encoder's accuracy.
E2E_SIZE = 128


@given(g=exact_elements(LAW.image), seed=st.integers(0, 2**16))
def test_model_exact_at_quarter_turns(emlp_model, g, seed):
    x = torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(seed))
    eqcheck.assert_equivariant(emlp_model, x, LAW.image, LAW.points, elements=[g], model="EMLP",
                               stage="end to end", name="EMLP: image -> mesh (C4 elements)")


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_model_exact_in_both_precisions(emlp_model, dtype):
    x = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(7))
    eqcheck.assert_equivariant(emlp_model, x, LAW.image, LAW.points, elements=[0, 2, 4, 6], dtype=dtype,
                               model="EMLP", stage="end to end", name=f"EMLP: image -> mesh ({dtype})")


def test_model_rounding_not_breakage(emlp_model):
    x = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(8))
    p = eqcheck.compare_precision(emlp_model, x, LAW.image, LAW.points, elements=[2, 4, 6])
    assert p.verdict == "rounding", p


def test_negative_control_shifted_origin_fails(emlp_model):
    """The authors' normalisation ``x -> (x + 16.87) / 67.14 - 0.5`` undone about the wrong
    origin leaves a constant offset on the output: the rotation axis moves off the optical axis.
    The same check that passes above must fail here."""
    offset = torch.tensor([16.87, 16.87, 16.87]) - 0.5 * 67.14

    def shifted(x):
        return emlp_model(x) + offset

    x = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(9))
    r = eqcheck.check_equivariance(shifted, x, LAW.image, LAW.points, elements=[2, 4, 6], record=False)
    assert r.status == "failed" and min(e.rel_max for e in r.elements) > 1e-2, eqcheck.format_result(r)


@pytest.mark.parametrize("name", ["MLP", "GNN"])
def test_baselines_are_not_equivariant(baselines, name):
    x = torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(10))
    r = eqcheck.check_equivariance(baselines[name], x, LAW.image, LAW.points, elements=[2, 4, 6],
                                   model=name, stage="end to end", name=f"{name}: image -> mesh (C4 elements)",
                                   expected="failed")
    assert r.status == "failed"
    assert min(e.rel_norm for e in r.elements) > 0.1, eqcheck.format_result(r)


def test_error_versus_angle_emlp_against_baselines(emlp_model, baselines, hand_scene):
    """The report's curve over 0..360 degrees on exact inputs (the hand rendered at each angle, so
    no curve point carries interpolation error): the EMLP dips to rounding at multiples of 90
    degrees; the baselines do not dip at all. Between, the untrained 5-block EMLP at 32 px (a 1x1
    latent) errs about as much as the baselines (measured ~1.0 vs ~1.5 at 45 degrees)."""
    render = hand_scene(32)
    angles = list(range(0, 361, 15))
    curves = {}
    so2 = SO2()
    with torch.no_grad():
        for name, model in {"EMLP": emlp_model, **baselines}.items():
            base = model(render(None).float())
            errs = []
            for a in angles:
                lhs = model(render(so2.element(degrees=a)).float())
                rhs = base @ rz_camera(a).T
                errs.append(float((lhs - rhs).norm() / rhs.norm()))
            curves[name] = errs
            record_entry("curves", {"name": "whole model error vs angle", "model": name, "stage": "end to end",
                                    "dtype": "float32", "angles_deg": angles, "rel_error": errs,
                                    "inputs": "hand rendered at each angle (exact by construction, 32 px)"})
    quarter = [i for i, a in enumerate(angles) if a % 90 == 0]
    assert max(curves["EMLP"][i] for i in quarter) < 1e-4
    for name in baselines:
        assert min(curves[name][i] for i in quarter if angles[i] % 360 != 0) > 0.1
    print("45-degree error on the rendered hand (32 px):",
          {n: round(c[angles.index(45)], 3) for n, c in curves.items()})


def test_per_layer_blame_names_the_broken_stage(emlp_model):
    """trace_equivariance reads every stage's declared representation; breaking the decoder (a
    fixed offset added after it) must be blamed on the decoder, with the stages before it clean."""
    x = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(12))
    good = eqcheck.trace_equivariance(emlp_model, x, C8.element(index=2), in_action=LAW.image, model_name="EMLP",
                                      name="EMLP per-layer, C8[2] (90°)")
    assert good.first_failure is None, good

    broken = copy.deepcopy(emlp_model)
    inner = broken.decoder
    offset = torch.randn(inner.out_points, 3, generator=torch.Generator().manual_seed(13))

    class Offset(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.inner = inner
            self.in_rep, self.out_rep = inner.in_rep, inner.out_rep
            self.in_points, self.out_points = inner.in_points, inner.out_points

        def forward(self, v):
            return self.inner(v) + offset

    broken.stages["decoder"] = Offset()
    bad = eqcheck.trace_equivariance(broken, x, C8.element(index=2), in_action=LAW.image, model_name="EMLP (broken decoder)",
                                     name="EMLP with a fixed offset after the decoder, C8[2] (90°)")
    assert bad.first_failure is not None and "decoder" in bad.first_failure, bad


def test_still_equivariant_after_optimiser_steps(emlp_model):
    """Equivariance is architectural: a few Adam steps on a random target leave it intact."""
    model = copy.deepcopy(emlp_model).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    g = torch.Generator().manual_seed(14)
    x, target = torch.rand(4, 3, 32, 32, generator=g), 50 * torch.randn(4, 954, 3, generator=g)
    losses = []
    for _ in range(3):
        opt.zero_grad()
        loss = ((model(x) - target) ** 2).mean()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0]  # last/first measured 0.934-0.985 over 6 init and data seeds
    eqcheck.assert_equivariant(model.eval(), x[:1], LAW.image, LAW.points, elements=[0, 2, 4, 6], model="EMLP",
                               stage="end to end", name="EMLP after 3 Adam steps (C4 elements)")


def test_lie_derivative_of_each_model_is_a_converged_derivative(emlp_model, baselines, smooth_images):
    """The local (continuous-rotation) equivariance error of Gruver et al. 2023, mean |Lf| of the
    mesh output relative to mean |f|. None of these models is SO(2)-equivariant (the EMLP is C8-
    equivariant, which says nothing about t -> 0), so no ordering is asserted; the figures go to
    the report. Asserted: the finite-difference estimate has converged (halving the step changes
    it by less than a factor 1.5), i.e. it measures a derivative, not rounding or resampling."""
    x = smooth_images(1, 32, seed=15).double()

    def rho_out(t):
        return rz_camera(math.degrees(t), dtype=torch.float64)

    for name, model in {"EMLP": emlp_model, **baselines}.items():
        with torch.no_grad():
            scale = float(copy.deepcopy(model).double()(x).abs().mean())
        values = [eqcheck.lie_derivative(model, x, out="features", fibre=rho_out, step=h, dtype="float64",
                                         model=name, layer="(model)", record=(h == 1e-2)).value / scale
                  for h in (1e-2, 5e-3)]
        assert math.isfinite(values[0]) and values[0] > 0
        assert 1 / 1.5 < values[0] / values[1] < 1.5, (name, values)


def _odd_error(result):
    return max(e.rel_norm for e in result.elements if not e.exact)


def _fibre_mutant(model, perm):
    """A deep copy of ``model`` whose encoder output has each field's 8 fibre channels permuted."""
    broken = copy.deepcopy(model)
    n = broken.encoder.out_type.size
    idx = torch.tensor([8 * f + j for f in range(n // 8) for j in perm])

    def hook(module, inputs, out):
        return type(out)(out.tensor[:, idx], out.type)

    broken.encoder.register_forward_hook(hook)
    return broken


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_model_every_c8_element_on_the_rendered_hand(shallow_emlp, hand_scene, dtype):
    """End to end at all eight C8 elements, no interpolation anywhere: the hand rendered at the
    rotated pose, the mesh compared exactly in the camera frame (Rz(-theta)). Quarter turns are
    asserted at rounding; the odd multiples of 45 degrees are measured and recorded for the
    report, not bounded (see E2E_SIZE's comment), only checked to have rotated."""
    from eqcheck.inputs import check_rendered

    model = copy.deepcopy(shallow_emlp).to(dtype)
    render = hand_scene(E2E_SIZE)
    r = check_rendered(model, lambda g: render(g).to(dtype), LAW.points, list(range(8)), group=C8,
                       rtol="measure", dtype=dtype, model="EMLP", stage="end to end",
                       name=f"EMLP (2 blocks): rendered hand -> mesh, all C8 ({dtype}; 45 degrees measured, unbounded)")
    quarter = max(e.rel_max for e in r.elements if e.exact)
    print(f"end to end, rendered hand {E2E_SIZE} px, {dtype}: quarter turns {quarter:.2g}, 45 degrees {_odd_error(r):.3g}")
    assert r.status == "passed" and all(e.status == "passed" for e in r.elements if e.exact), eqcheck.format_result(r)
    assert all(e.status == "untested" for e in r.elements if not e.exact)
    assert _odd_error(r) > 1e-4, "off the grid: a rounding-level error means nothing was rotated"


@pytest.mark.slow
def test_end_to_end_45_degrees_on_several_hands_is_measured(shallow_emlp, hand_scene):
    """The figures behind E2E_SIZE's comment: correct vs fibre mutants on four hands (printed)."""
    from eqcheck.inputs import check_rendered
    model = copy.deepcopy(shallow_emlp).double()
    rows = []
    for index in range(4):
        render = hand_scene(E2E_SIZE, index)
        errs = [_odd_error(check_rendered(m, render, LAW.points, [1, 3], group=C8, rtol=10.0, record=False))
                for m in (model, _fibre_mutant(model, [1, 0, 3, 2, 5, 4, 7, 6]), _fibre_mutant(model, [(5 * j) % 8 for j in range(8)]))]
        rows.append(errs)
        print(f"hand {index}: correct {errs[0]:.3g}, pair-swap {errs[1]:.3g}, x5 {errs[2]:.3g}")
    assert all(r[0] > 1e-4 for r in rows)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_every_c8_element_on_the_real_data_path_after_the_encoder(shallow_emlp, hand_scene, dtype):
    """The composition behind the end-to-end law at 45 degrees, checked on the rendered hand itself:
    every stage after the encoder is exact at all eight C8 elements *on the input it really gets*
    (forward hooks record it). The vector map is checked under the latent's fibre action alone
    (it pools over the grid, so any rearrangement of the pixels leaves it unchanged), the
    projection, decoder and camera frame under their declared SO(2) / SO(3) actions. Then
    ``M(render(g)) - g M(render(e)) = T(V(E(render(g)))) - T(V(rho(g) E(render(e))))`` with ``T``
    exactly equivariant: the whole end-to-end residual at 45 degrees is the encoder's own, which
    properties/test_encoder.py judges by its refinement verdict (and kills the 45-degree-only
    mutants there with a 10x+ margin)."""
    from eqcheck import FieldTypeAction

    model = copy.deepcopy(shallow_emlp).to(dtype)
    seen: dict = {}
    hooks = [model.stages[n].register_forward_hook(lambda m, i, o, n=n: seen.__setitem__(n, i[0]))
             for n in ("vector_map", "projection", "decoder", "camera_frame")]
    with torch.no_grad():
        model(hand_scene(E2E_SIZE)(None).to(dtype))
    for h in hooks:
        h.remove()
    latent = seen["vector_map"].tensor  # (B, C, n, n)
    b, c, n, _ = latent.shape
    fibres = latent.permute(0, 2, 3, 1).reshape(b * n * n, c)  # one fibre per pixel: rho(g) acts on each

    def vector_map(z):
        return model.vector_map(z.reshape(b, n, n, c).permute(0, 3, 1, 2))

    checks = {
        "vector map": (vector_map, fibres, FieldTypeAction(model.encoder.out_type, spatial=False), model.vector_map.out_rep),
        "projection": (model.projection, seen["projection"], model.projection.in_rep, model.projection.out_rep),
        "decoder": (model.decoder, seen["decoder"], model.decoder.in_rep, model.decoder.out_rep),
        "camera frame": (model.camera_frame, seen["camera_frame"], model.camera_frame.in_rep, model.camera_frame.out_rep),
    }
    for stage, (fn, x, ia, oa) in checks.items():
        r = eqcheck.check_equivariance(fn, x, ia, oa, elements=[C8.element(index=k) for k in range(8)], dtype=dtype,
                                       model="EMLP", stage=stage,
                                       name=f"{stage} on the rendered hand's own path, all C8 ({dtype})")
        assert r.status == "passed" and len(r.elements) == 8, eqcheck.format_result(r)
        odd = max(e.rel_max for e in r.elements if e.radians is not None and abs(math.degrees(e.radians) % 90 - 45) < 1e-6)
        print(f"{stage} on the rendered hand's path, {dtype}: worst 45-degree error {odd:.2g} (rounding)")


def test_negative_control_c4_only_stage_fails_on_the_real_data_path(shallow_emlp, hand_scene):
    """The same check on a stage that is right on C4 and wrong on C8 (the vectors cubed component
    by component before the projection: (x, y) -> (x^3, y^3) commutes with the quarter turns
    only) passes at the quarter turns and fails at every odd multiple of 45 degrees."""
    model = copy.deepcopy(shallow_emlp).double()
    seen: dict = {}
    hook = model.projection.register_forward_hook(lambda m, i, o: seen.__setitem__("v", i[0]))
    with torch.no_grad():
        model(hand_scene(E2E_SIZE)(None).double())
    hook.remove()
    r = eqcheck.check_equivariance(lambda v: model.projection(v**3), seen["v"], model.projection.in_rep,
                                   model.projection.out_rep, elements=[C8.element(index=k) for k in range(8)],
                                   record=False)
    assert r.status == "failed", eqcheck.format_result(r)
    quarter = [e for e in r.elements if abs(math.degrees(e.radians) % 90) < 1e-6 or abs(math.degrees(e.radians) % 90 - 90) < 1e-6]
    assert len(quarter) == 4 and all(e.status == "passed" for e in quarter), eqcheck.format_result(r)
    assert sum(e.status == "failed" for e in r.elements) == 4, eqcheck.format_result(r)


#: A trained EMLP (the ``cpu`` schedule's model, 64 px; provenance in properties/data/README.md):
#: trained, its vectors carry the hand's orientation, so the end-to-end 45-degree error says
#: something (untrained, it is O(1) for the correct model and its mutants alike; E2E_SIZE's note).
#: Measured on hands 0-5 (float32 and float64 alike): 0.092 0.211 0.402 0.264 0.073 0.142, mean
#: 0.197; the demo's trained MLP 1.29-1.82 (mean 1.56) and GNN 1.38-1.92 (mean 1.61) on the same
#: hands; the same schedule with the paper's max pools 0.11-0.44 (mean 0.26).
TRAINED = "properties/data/emlp-cpu-trained.pt"
TRAINED_SIZE = 64
HANDS = range(6)


@pytest.fixture(scope="module")
def trained_emlp():
    from pathlib import Path

    from eqhand.inference import model_from_checkpoint

    path = Path(__file__).resolve().parent / "data" / Path(TRAINED).name
    return model_from_checkpoint(path)[0].eval()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
def test_trained_model_every_c8_element_on_rendered_hands(trained_emlp, hand_scene, dtype):
    """The trained model end to end at all eight C8 elements on six rendered hands (no
    interpolation anywhere): the quarter turns at rounding, the odd multiples of 45 degrees within
    the labelled FALLBACK bound for gross breakage (one size: the model was trained at 64 px, so
    no refinement ladder; eqcheck.inputs.refinement.FALLBACK_BOUND)."""
    from eqcheck.inputs import check_rendered
    from eqcheck.inputs.refinement import FALLBACK_BOUND

    model = copy.deepcopy(trained_emlp).to(dtype)
    odd = []
    for index in HANDS:
        render = hand_scene(TRAINED_SIZE, index)
        r = check_rendered(model, lambda g: render(g).to(dtype), LAW.points, list(range(8)), group=C8,
                           rtol=FALLBACK_BOUND, dtype=dtype, record=index == 0, model="EMLP (trained)",
                           stage="end to end",
                           name=f"trained EMLP: rendered hand -> mesh, all C8 ({dtype}; 45 degrees: FALLBACK bound {FALLBACK_BOUND})")
        assert r.status == "passed", eqcheck.format_result(r)
        odd.append(_odd_error(r))
    print(f"trained EMLP end to end at 45 degrees ({dtype}, {TRAINED_SIZE} px, hands {list(HANDS)}): "
          + " ".join(f"{e:.3f}" for e in odd) + f"; mean {sum(odd) / len(odd):.3f}")


@pytest.mark.parametrize("mutant", ["x5", "reversed"])
def test_negative_control_trained_fibre_mutants_fail_end_to_end(trained_emlp, hand_scene, mutant):
    """The same check on the trained model with its encoder's fibres permuted (x5: exact at the
    quarter turns, wrong at 45 degrees; reversed: a reflection) fails on every hand. The pair-swap
    mutant is killed at the encoder (properties/test_encoder.py), not here: trained, its end-to-end
    45-degree error (0.25-0.55 on these hands, mean 0.38) overlaps the correct model's (0.07-0.40,
    mean 0.20). Measured: x5 1.05-2.16, reversed 1.34-1.57."""
    from eqcheck.inputs import check_rendered
    from eqcheck.inputs.refinement import FALLBACK_BOUND

    perm = {"x5": [(5 * j) % 8 for j in range(8)], "reversed": [0, 7, 6, 5, 4, 3, 2, 1]}[mutant]
    broken = _fibre_mutant(trained_emlp, perm)
    for index in HANDS:
        render = hand_scene(TRAINED_SIZE, index)
        r = check_rendered(broken, lambda g: render(g).float(), LAW.points, [1, 3, 5, 7], group=C8,
                           rtol=FALLBACK_BOUND, record=False)
        assert r.status == "failed", (index, eqcheck.format_result(r))
