"""The MLP and GNN baselines: shapes and units, Table 3's sizes on the meta device, their large
rotation error (so the equivariance checks discriminate), and bad input."""

from __future__ import annotations

import pytest
import torch

from eqcheck.actions import ImageToMesh
from eqcheck.groups import C
from eqhand.baselines import (
    CNNEncoder,
    GNNBaseline,
    MLPBaseline,
    MLPDecoder,
    MLPReshaper,
    baseline_config,
    chebyshev_laplacian,
)
from eqhand.hand.template import template
from eqhand.apps.parameters import PAPER_TABLE3
from eqhand.sizes import SIZES

TINY = dict(image_size=32, channels=4, encoder_widths=(16,), latent=16, reshaper_hidden=(16,),
            decoder_hidden=(16,), gnn_hidden=(4,))


@pytest.fixture(scope="module")
def laplacian() -> torch.Tensor:
    t = template()
    return chebyshev_laplacian(t.faces, t.n_vertices)


def numel(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


@pytest.mark.parametrize("kind", ["mlp", "gnn"])
def test_shapes_units_and_large_rotation_error(kind, laplacian):
    torch.manual_seed(0)
    cfg = baseline_config("small", **TINY)
    model = (MLPBaseline(cfg) if kind == "mlp" else GNNBaseline(cfg, laplacian=laplacian)).eval()
    x = torch.rand(3, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    law = ImageToMesh(C(8))
    with torch.no_grad():
        y = model(x)
        assert y.shape == (3, 954, 3) and torch.isfinite(y).all()
        errors = [((model(law.image(g, x)) - law.points(g, y)).norm() / y.norm()).item()
                  for g in (C(8).element(index=k) for k in (2, 4, 6))]
    print(f"{kind} baseline, relative error at 90/180/270 degrees: {[f'{e:.3g}' for e in errors]}")
    assert min(errors) > 0.1, errors  # no symmetry built in: the check must see it


def test_paper_size_reproduces_table_3_on_the_meta_device():
    cfg = SIZES["paper"]["cnn"]
    with torch.device("meta"):
        mlp = MLPBaseline(cfg)
        gnn = GNNBaseline(cfg, laplacian=torch.empty(954, 954))
    assert next(mlp.parameters()).is_meta
    for model, paper in ((mlp, PAPER_TABLE3["mlp"]), (gnn, PAPER_TABLE3["gnn"])):
        for part, expected in zip((model.encoder, model.reshaper, model.decoder), paper[:3]):
            assert abs(numel(part) / 1e6 / expected - 1) < 0.01, (type(part).__name__, numel(part), expected)
    assert abs(numel(mlp) / 1e6 / PAPER_TABLE3["mlp"][3] - 1) < 0.01


def test_small_size_is_small_and_trains(laplacian):
    torch.manual_seed(2)
    model = GNNBaseline(SIZES["small"]["cnn"], laplacian=laplacian)
    assert numel(model) < 1e6 and numel(MLPBaseline(SIZES["small"]["cnn"])) < 5e6
    x, target = torch.rand(2, 3, 64, 64), 50 * torch.randn(2, 954, 3)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(3):
        opt.zero_grad()
        loss = (model(x) - target).square().mean()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    # last/first measured 0.992-0.996 over init seeds 0-9: a 0.4 % fall, far above rounding (1e-7)
    assert losses[-1] < losses[0], losses


def test_bad_input_and_arguments(laplacian):
    model = MLPBaseline(baseline_config("small", **TINY))
    with pytest.raises(ValueError, match="built for 32x32"):
        model(torch.rand(1, 3, 64, 64))
    with pytest.raises(ValueError, match=r"expected \(B, 3, H, W\)"):
        model(torch.rand(1, 1, 32, 32))
    with pytest.raises(ValueError, match="multiple of 2\\*\\*num_blocks"):
        CNNEncoder(image_size=48)
    with pytest.raises(ValueError, match="latent"):
        MLPReshaper(8, 954, ())(torch.rand(2, 9))
    with pytest.raises(ValueError, match="from the reshaper"):
        MLPDecoder(954, 954, ())(torch.rand(2, 10))
    with pytest.raises(ValueError, match="unknown baseline settings"):
        baseline_config("small", width=3)
    with pytest.raises(ValueError, match="vertices"):
        GNNBaseline(baseline_config("small", out_points=100), laplacian=laplacian)
    with pytest.raises(ValueError, match="split evenly"):
        GNNBaseline(baseline_config("small", reshaper_out=100), laplacian=laplacian)
    assert baseline_config("small", encoder_widths=[8, 8]).encoder_widths == (8, 8)  # JSON lists
