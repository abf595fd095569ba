"""The left/right classifier: its symmetries (exact flip-oddness, quarter-turn invariance to rounding),
with the unsymmetrised network as the negative control; the shipped weights tell left from right on
fresh synthetic hands of both sides and both worlds at any in-plane angle; the CLI's ``--hand auto``."""

import numpy as np
import pytest
import torch

from eqhand.data.synthetic import SynthConfig, generate_records
from eqhand.data.samples import record_to_sample
from eqhand.hand.handedness import chirality
from eqhand.handedness_classifier import (INPUT_SIZE, PROVENANCE, WEIGHTS, ClassifiedHand, HandednessNet,
                                          classify_hand, load_classifier, symmetric_score)

#: The accuracy the issue asks for, on each side separately.
ACCURACY = 0.98


def _images(n=6, seed=0):
    return torch.rand(n, 3, INPUT_SIZE, INPUT_SIZE, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("trained", [False, True])
def test_flip_odd_and_quarter_turn_invariant(trained):
    g = load_classifier() if trained else HandednessNet(8).eval()
    x = _images()
    s = symmetric_score(g, x)
    # the flip swaps the two sums of the same eight per-image outputs: exact
    assert torch.equal(symmetric_score(g, torch.flip(x, dims=(-1,))), -s)
    for k in (1, 2, 3):  # the four turns are summed in another order: equal to rounding
        torch.testing.assert_close(symmetric_score(g, torch.rot90(x, k, dims=(-2, -1))), s, atol=1e-5, rtol=1e-5)


def test_negative_control_the_plain_network_has_neither_symmetry():
    torch.manual_seed(0)
    g = HandednessNet(8).eval()
    x = _images()
    with torch.no_grad():
        plain = g(x)
        assert (g(torch.flip(x, dims=(-1,))) + plain).abs().max() > 1e-3
        assert (g(torch.rot90(x, 1, dims=(-2, -1))) - plain).abs().max() > 1e-3


def test_weights_ship_with_their_provenance():
    import json

    prov = json.loads(PROVENANCE.read_text())
    assert WEIGHTS.stat().st_size == prov["bytes"] < 1_000_000
    assert prov["val_accuracy"] >= ACCURACY and "command" in prov and prov["train"]


@pytest.fixture(scope="module")
def fresh_hands():
    """60 hands per world, half of them left, at any in-plane angle, from a seed no training set used."""
    out = []
    for world in ("default", "realcrops"):
        cfg = SynthConfig.named(world, size=128, left_fraction=0.5, rotation_range_deg=180.0)
        for rec in generate_records(60, seed=11, config=cfg, split="val"):
            out.append((record_to_sample(rec, INPUT_SIZE)["image"], bool(chirality(rec["joints3d"]) < 0), world))
    return out


def test_tells_left_from_right_on_fresh_hands_of_both_sides(fresh_hands):
    got = classify_hand(torch.stack([x for x, _, _ in fresh_hands]))
    truth = np.array([left for _, left, _ in fresh_hands])
    said = np.array([d.is_left for d in got])
    for side in (True, False):
        sel = truth == side
        assert sel.sum() >= 40  # both sides well represented
        acc = float((said[sel] == truth[sel]).mean())
        assert acc >= ACCURACY, f"{'left' if side else 'right'} hands: accuracy {acc:.3f} < {ACCURACY}"
    assert all(0.5 <= d.confidence <= 1.0 for d in got)


def test_classified_hand_is_a_handedness_and_keeps_its_decisions():
    hand = ClassifiedHand()
    x = _images(4)
    left = hand(x)
    assert left.dtype == torch.bool and left.shape == (4,)
    assert [d.is_left for d in hand.last] == left.tolist()
    assert torch.equal(hand(torch.flip(x, dims=(-1,))), ~left) or any(d.p_left == 0.5 for d in hand.last)


def test_missing_weights_say_how_to_make_them(tmp_path):
    with pytest.raises(FileNotFoundError, match="python -m eqhand.handedness_classifier train"):
        load_classifier(tmp_path / "none.pt")
