"""The checkpoint checksum (eqhand.checksum): intact trees verify, any changed leaf is named first."""

import copy

import pytest
import torch

from eqhand import checksum


def tree():
    g = torch.Generator().manual_seed(0)
    return {"format": 1, "epoch": 3, "train_config": {"lr": 1e-3, "betas": (0.9, 0.999)},
            "model": {"a.weight": torch.randn(4, 3, generator=g), "a.bias": torch.randn(4, generator=g),
                      "flag": torch.tensor(True), "step": torch.tensor(7)},
            "optimizer": {"state": {0: {"exp_avg": torch.randn(4, 3, generator=g)}},
                          "param_groups": [{"lr": 1e-3, "params": [0]}]},
            "rng": {"cuda": [torch.zeros(3, dtype=torch.uint8)], "python": {"internal": [1, 2, 3]}}}


def test_leaves_are_the_tensors_and_the_tensor_free_subtrees():
    paths = [p for p, _ in checksum.leaves(tree())]
    assert paths == ["format", "epoch", "train_config", "model.a.weight", "model.a.bias", "model.flag", "model.step",
                     "optimizer.state.0.exp_avg", "optimizer.param_groups", "rng.cuda.0", "rng.python"]


def test_an_intact_tree_verifies_and_a_stored_record_is_left_out():
    t = tree()
    record = checksum.digest_of(t)
    t[checksum.DIGEST_KEY] = record
    assert checksum.digest_problem(record) is None
    assert checksum.damaged_keys(t, record) == []
    assert checksum.damaged_keys(copy.deepcopy(t), record) == []  # copies (other storages) verify too


@pytest.mark.parametrize("change, first", [
    (lambda t: t["model"]["a.weight"].view(torch.int32).view(-1)[5].bitwise_xor_(1), "model.a.weight"),  # one bit
    (lambda t: t["optimizer"]["state"][0]["exp_avg"].mul_(-1), "optimizer.state.0.exp_avg"),
    (lambda t: t["train_config"].update(lr=2e-3), "train_config"),
    (lambda t: t.update(epoch=4), "epoch"),
    (lambda t: t["model"].update(step=torch.tensor(7.0)), "model.step"),  # same value, another dtype
    (lambda t: t["model"].update({"a.weight": t["model"]["a.weight"].reshape(3, 4)}), "model.a.weight"),  # shape
    (lambda t: t["model"].pop("a.bias"), "model.a.bias"),  # a leaf removed
    (lambda t: t["model"].update(extra=torch.zeros(1)), "model.extra"),  # a leaf added
])
def test_any_change_names_its_leaf_first(change, first):
    t = tree()
    record = checksum.digest_of(t)
    change(t)
    assert checksum.damaged_keys(t, record)[:1] == [first]


def test_changes_are_reported_in_saved_order():
    t = tree()
    record = checksum.digest_of(t)
    t["optimizer"]["state"][0]["exp_avg"].zero_()
    t["model"]["a.bias"].zero_()
    assert checksum.damaged_keys(t, record) == ["model.a.bias", "optimizer.state.0.exp_avg"]


def test_a_damaged_record_is_described():
    assert "format" in checksum.digest_problem({"format": "md5"})
    assert "damaged" in checksum.digest_problem({"format": checksum.DIGEST_FORMAT, "leaves": {"a": "xyz"}})
    assert "format" in checksum.digest_problem([1, 2])
