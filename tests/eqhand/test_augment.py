"""eqhand.augment: off is the identity, draws are seeded, the geometric jitter is rotation-symmetric."""

import pytest
import torch

from eqhand.augment import Augment, augment_images, epoch_generator
from eqhand.errors import UsageError


def _images(b=4, s=32, seed=0):
    return torch.rand(b, 3, s, s, generator=torch.Generator().manual_seed(seed))


def test_off_is_the_batch_itself_and_draws_nothing():
    x = _images()
    g = epoch_generator(0, 3)
    state = g.get_state()
    assert augment_images(x, {}, g) is x
    assert torch.equal(g.get_state(), state)


def test_same_seed_and_epoch_give_the_same_batch_and_another_epoch_another():
    aug = Augment(brightness=0.3, contrast=0.2, saturation=0.2, colour=0.1, noise=0.02, scale=0.1, translate=0.1)
    x = _images()
    a = augment_images(x, aug, epoch_generator(1, 2))
    b = augment_images(x, aug, epoch_generator(1, 2))
    c = augment_images(x, aug, epoch_generator(1, 3))
    assert torch.equal(a, b)  # the same draws, the same arithmetic: equal by construction
    assert (a - c).abs().max() > 1e-3
    assert a.min() >= 0 and a.max() <= 1 and a.shape == x.shape


def test_brightness_scales_within_its_range():
    x = torch.full((64, 3, 8, 8), 0.5)
    y = augment_images(x, Augment(brightness=0.2), epoch_generator(0, 0))
    ratio = (y / x).flatten(1)
    assert torch.allclose(ratio.min(1).values, ratio.max(1).values)  # one factor per image
    assert ratio.min() >= 0.8 - 1e-6 and ratio.max() <= 1.2 + 1e-6
    assert ratio.std() > 0.05  # and it does vary


def test_zoom_moves_a_pixel_away_from_the_centre():
    x = torch.zeros(1, 3, 33, 33)
    x[..., 16, 24] = 1.0  # 8 px right of the centre
    aug = Augment(scale=0.5)
    for seed in range(5):
        g = epoch_generator(seed, 0)
        s = 1.0 + 0.5 * (2.0 * torch.rand(1, generator=epoch_generator(seed, 0), dtype=torch.float64) - 1.0)
        y = augment_images(x, aug, g)
        col = float((y[0, 0].sum(0) * torch.arange(33.0)).sum() / y[0, 0].sum())
        assert col - 16 == pytest.approx(8 * float(s), abs=0.6)


def test_geometric_jitter_is_rotation_symmetric_in_distribution():
    """Mean displacement of a centred blob over many draws stays at the centre (no preferred direction)."""
    x = torch.zeros(400, 1, 33, 33)
    x[..., 14:19, 14:19] = 1.0
    y = augment_images(x.expand(-1, 3, -1, -1).contiguous(), Augment(translate=0.3), epoch_generator(0, 0))[:, 0]
    grid = torch.arange(33.0) - 16
    cx = (y.sum(1) * grid).sum(1) / y.sum((1, 2))
    cy = (y.sum(2) * grid).sum(1) / y.sum((1, 2))
    assert abs(float(cx.mean())) < 0.4 and abs(float(cy.mean())) < 0.4  # 400 draws: standard error ~0.15 px
    assert float(torch.sqrt(cx**2 + cy**2).max()) <= 0.3 * 16 + 0.6  # within the disc


def test_bad_settings_are_refused_with_the_known_keys():
    with pytest.raises(UsageError, match="unknown augment settings.*rotate"):
        Augment.from_dict({"rotate": 10})
    with pytest.raises(UsageError, match=r"\[0, 1\)"):
        Augment(scale=1.5)
