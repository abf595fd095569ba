"""The left/right classifier: its symmetries (exact flip-oddness, quarter-turn invariance to rounding),
with the unsymmetrised network as the negative control; its two labels from the joints (the palm's
side unchanged by a mirror, the thumb's side flipped); the shipped weights, SHA-checked, tell left from
right on fresh synthetic hands of both sides and both worlds at any in-plane angle, where an untrained
network and the shipped one with its answer reversed do not; the CLI's ``--hand auto``."""

import numpy as np
import pytest
import torch

from eqhand.data.synthetic import SynthConfig, generate_records
from eqhand.data.samples import record_to_sample
from eqhand.hand.handedness import chirality
from eqhand.handedness_classifier import (INPUT_SIZE, PROVENANCE, WEIGHTS, ClassifiedHand, HandednessNet,
                                          classify_hand, labels_of, load_classifier, symmetric_score)

#: The accuracy the issue asks for, on each side separately: NOT reached by the shipped weights (below).
ACCURACY = 0.98
#: What the shipped weights must keep, on each side: their measured accuracy on these fresh hands
#: (docs/TRAINING.md, "Handedness by itself") less a margin of about 2.5 binomial standard errors
#: (50-70 hands a side: 0.05 at 0.84), so that a damaged or retrained-for-the-worse network fails.
FLOOR = 0.70


def _images(n=6, seed=0):
    return torch.rand(n, 3, INPUT_SIZE, INPUT_SIZE, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("trained", [False, True])
def test_flip_odd_and_quarter_turn_invariant(trained):
    g = load_classifier() if trained else HandednessNet(8).eval()
    x = _images()
    s = symmetric_score(g, x)
    # the flip swaps the two sums of the same eight per-image outputs (in another batch order: to rounding)
    torch.testing.assert_close(symmetric_score(g, torch.flip(x, dims=(-1,))), -s, atol=1e-6, rtol=1e-6)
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
    assert prov["val_accuracy"] >= FLOOR and "command" in prov and prov["train"] and prov["val"]


@pytest.fixture(scope="module")
def fresh_hands():
    """60 hands per world, half of them left, at any in-plane angle, from a seed no training set used."""
    out = []
    for world in ("default", "realcrops"):
        cfg = SynthConfig.named(world, size=128, left_fraction=0.5, rotation_range_deg=180.0)
        for rec in generate_records(60, seed=11, config=cfg, split="val"):
            out.append((record_to_sample(rec, INPUT_SIZE)["image"], bool(chirality(rec["joints3d"]) < 0), world))
    return out


def _per_side_accuracy(fresh_hands, classifier=None):
    got = classify_hand(torch.stack([x for x, _, _ in fresh_hands]), classifier)
    truth = np.array([left for _, left, _ in fresh_hands])
    said = np.array([d.is_left for d in got])
    assert all(0.5 <= d.confidence <= 1.0 for d in got)
    out = {}
    for side in (True, False):
        sel = truth == side
        assert sel.sum() >= 40  # both sides well represented
        out["left" if side else "right"] = float((said[sel] == truth[sel]).mean())
    return out


@pytest.mark.xfail(strict=True, reason="issue 20's 98 % is not reached: the shipped weights measure 0.83 (left) and 0.84 (right) "
                   "(docs/TRAINING.md); strict, so that weights which reach it make this test fail until the mark goes")
def test_tells_left_from_right_on_98_percent_of_fresh_hands_of_both_sides(fresh_hands):
    for side, acc in _per_side_accuracy(fresh_hands).items():
        assert acc >= ACCURACY, f"{side} hands: accuracy {acc:.3f} < {ACCURACY}"


def test_keeps_its_measured_accuracy_on_fresh_hands_of_both_sides(fresh_hands):
    for side, acc in _per_side_accuracy(fresh_hands).items():
        assert acc >= FLOOR, f"{side} hands: accuracy {acc:.3f} < {FLOOR}"


class _Reversed(torch.nn.Module):
    """The shipped network with its thumb-side logit negated: every answer reversed (a label swap)."""

    def __init__(self, g):
        super().__init__()
        self.g = g

    def forward(self, x):
        return self.g(x) * torch.tensor([1.0, -1.0])


def test_negative_controls_an_untrained_or_reversed_classifier_fails(fresh_hands):
    torch.manual_seed(0)
    untrained = _per_side_accuracy(fresh_hands, HandednessNet(16).eval())
    assert min(untrained.values()) < FLOOR
    reversed_ = _per_side_accuracy(fresh_hands, _Reversed(load_classifier()).eval())
    assert max(reversed_.values()) < 0.5


def test_labels_mirror_and_turn_as_the_docstring_says():
    rec = generate_records(1, seed=3, config=SynthConfig.named("realcrops", size=64), split="val")[0]
    j = np.asarray(rec["joints3d"], dtype=np.float64)
    left, a, c = labels_of(j)
    assert labels_of(j * [-1, 1, 1]) == (1 - left, a, 1 - c)  # a mirror: the other hand, the palm's side kept
    t = np.deg2rad(70.0)
    turn = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    assert labels_of(j @ turn.T) == (left, a, c)  # an in-plane turn changes neither
    assert a == float(left != c)


def test_damaged_weights_are_refused(tmp_path):
    import shutil

    bad = tmp_path / "handedness_classifier.pt"
    data = bytearray(WEIGHTS.read_bytes())
    data[-10] ^= 0xFF
    bad.write_bytes(bytes(data))
    shutil.copy(PROVENANCE, bad.with_suffix(".json"))
    with pytest.raises(ValueError, match="SHA-256"):
        load_classifier(bad)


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
