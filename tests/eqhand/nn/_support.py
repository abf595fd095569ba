"""Shared test helpers: float64 rotations from eqcheck's Haar samplers and an equivariance error."""

from __future__ import annotations

import torch
from emlp.groups import SO

from eqcheck.groups import SO2, SO3
from eqhand.nn import TensorLayout

GROUPS = {"SO(2)": SO(2), "SO(3)": SO(3)}
SAMPLERS = {"SO(2)": SO2(), "SO(3)": SO3()}


def rotations(group_name: str, n: int = 4, seed: int = 0) -> list[torch.Tensor]:
    """``n`` Haar-random float64 rotation matrices of the named group."""
    return [g.matrix for g in SAMPLERS[group_name].sample(n, generator=seed)]


def equivariance_error(
    fn, x: torch.Tensor, layout_in: TensorLayout, layout_out: TensorLayout, mats: list[torch.Tensor]
) -> float:
    """``max_g max|f(x rho_in(g)^T) - f(x) rho_out(g)^T| / max|f(x) rho_out(g)^T|``."""
    worst = 0.0
    with torch.no_grad():
        y = fn(x)
        for g in mats:
            rin = layout_in.rho(g).to(x.dtype)
            rout = layout_out.rho(g).to(x.dtype)
            expected = y @ rout.T
            got = fn(x @ rin.T)
            worst = max(worst, ((got - expected).abs().max() / expected.abs().max()).item())
    return worst


TOL = {torch.float64: 1e-10, torch.float32: 1e-5}
