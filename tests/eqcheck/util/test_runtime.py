"""Calling a model under test: a tuple goes in as several arguments only when the model takes them."""

import torch

from eqcheck.util.runtime import caller, takes_parts


class Two(torch.nn.Module):
    def forward(self, x, y, weight=None):
        return x + y


class One(torch.nn.Module):
    def forward(self, inputs):
        return inputs[0] - inputs[1]


def test_tuples_are_splatted_for_two_argument_forwards_only():
    a, b = torch.ones(2), 2 * torch.ones(2)
    assert takes_parts(Two(), (a, b)) and not takes_parts(One(), (a, b))
    assert takes_parts(lambda *xs: sum(xs), (a, b, a)) and not takes_parts(Two(), (a, b, a))
    assert not takes_parts(Two(), a)
    assert caller(Two())((a, b)).tolist() == [3.0, 3.0]
    assert caller(One())((a, b)).tolist() == [-1.0, -1.0]
