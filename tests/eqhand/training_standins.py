"""Tiny stand-ins for the tests of losses/train/evaluate/predict/distributed: a mesh, data, models.

They keep these tests fast and independent of the real model: the data is a random 954-vertex
template turned in-plane (the image shows a bar at the same angle), and ``SymmetrisedNet`` is made
exactly C4-equivariant by group averaging, ``f(x) = mean_k h(rot90(x, k)) @ A_k`` with
``A_k = Rz(-k 90deg)`` (camera frame), so ``f(rot90(x, k)) = f(x) @ A_k^T``.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.utils.data import Dataset

from eqhand.blueprint import Blueprint
from eqhand.hand.mesh import Mesh, template_mesh

N_VERTICES = 954
TOPOLOGY_HASH = "standin-chain-954"


def neighbours() -> list[list[int]]:
    """A closed chain: vertex i neighbours i - 1 and i + 1."""
    n = N_VERTICES
    return [[(i - 1) % n, (i + 1) % n] for i in range(n)]


def faces() -> torch.Tensor:
    n = N_VERTICES
    return torch.tensor([[i, (i + 1) % n, (i + 2) % n] for i in range(0, n - 2, 3)], dtype=torch.int64)


def rz_cam(theta_deg: float) -> torch.Tensor:
    """Rz(-theta): camera-frame rotation for a CCW image rotation by theta."""
    a = math.radians(-theta_deg)
    c, s = round(math.cos(a), 12), round(math.sin(a), 12)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class BarData(Dataset):
    """``n`` samples: a template mesh scaled and turned by ``angle``; the image draws a bar at that angle."""

    def __init__(self, n: int, size: int = 16, seed: int = 0, max_angle: float = 30.0) -> None:
        g = torch.Generator().manual_seed(1234)
        self.template = 40.0 * torch.randn(N_VERTICES, 3, generator=g)
        g = torch.Generator().manual_seed(seed)
        self.angles = (torch.rand(n, generator=g) * 2 - 1) * max_angle
        self.scales = 0.8 + 0.4 * torch.rand(n, generator=g)
        self.size = size
        yy, xx = torch.meshgrid(torch.arange(size) - (size - 1) / 2, torch.arange(size) - (size - 1) / 2, indexing="ij")
        self.grid = (xx.float(), yy.float())

    def __len__(self) -> int:
        return len(self.angles)

    def __getitem__(self, i: int) -> dict:
        a, s = float(self.angles[i]), float(self.scales[i])
        # screen CCW angle a (y down): direction (cos a, -sin a) in (u, v)
        du, dv = math.cos(math.radians(a)), -math.sin(math.radians(a))
        xx, yy = self.grid
        along = xx * du + yy * dv
        across = -xx * dv + yy * du
        bar = torch.exp(-(across ** 2) / 2.0) * (along > 0).float() * s
        image = torch.stack([bar, 0.5 * bar, torch.full_like(bar, 0.2)]).clamp(0, 1)
        verts = s * self.template @ rz_cam(a).T
        K = torch.tensor([[2.0 * self.size, 0, (self.size - 1) / 2], [0, 2.0 * self.size, (self.size - 1) / 2], [0, 0, 1]])
        root = torch.tensor([0.0, 0.0, 500.0])
        return {"image": image, "vertices": verts, "vertices_cam": verts + root, "K": K, "root": root,
                "rotation_deg": a, "index": i, "mask": bar > 0.1}


class PlainNet(nn.Module):
    """A small CNN -> MLP -> (B, 954, 3): not equivariant (the negative control)."""

    def __init__(self, width: int = 8, dropout: float = 0.0) -> None:
        super().__init__()
        self.conv = nn.Sequential(nn.Conv2d(3, width, 3, padding=1), nn.ReLU(), nn.Conv2d(width, width, 3, padding=1),
                                  nn.ReLU(), nn.AdaptiveAvgPool2d(4), nn.Flatten())
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(16 * width, 32)
        self.basis = nn.Parameter(0.1 * torch.randn(32, N_VERTICES * 3))
        self.mean = nn.Parameter(torch.zeros(N_VERTICES, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = torch.tanh(self.head(self.drop(self.conv(x))))
        return 40.0 * (self.mean + (z @ self.basis).view(-1, N_VERTICES, 3))


class SymmetrisedNet(nn.Module):
    """``mean_k h(rot90(x, k)) @ Rz(-90k)``: exactly equivariant to C4 (image CCW, mesh by Rz(-theta))."""

    def __init__(self, width: int = 8, dropout: float = 0.0) -> None:
        super().__init__()
        self.h = PlainNet(width, dropout)
        self.register_buffer("a", torch.stack([rz_cam(90.0 * k) for k in range(4)]), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.stack([self.h(torch.rot90(x, k, dims=(-2, -1))) @ self.a[k] for k in range(4)]).mean(0)


def model_fn(config: dict) -> nn.Module:
    """Build a stand-in from a model config ``{"name": "standin_sym" | "standin_plain", "overrides": {...}}``."""
    kinds = {"standin_sym": SymmetrisedNet, "standin_plain": PlainNet}
    return kinds[config["name"]](**config.get("overrides", {}))


def mesh() -> Mesh:
    """The stand-in chain as an :class:`eqhand.hand.mesh.Mesh`."""
    return Mesh(faces=faces(), topology_hash=TOPOLOGY_HASH, neighbours=neighbours())


def blueprint() -> Blueprint:
    """The stand-in models (:func:`model_fn`) on the stand-in chain (:func:`mesh`)."""
    return Blueprint(build=model_fn, mesh=mesh())


def standin_models_on_template() -> Blueprint:
    """The stand-in models on the real hand template (its topology hash, so the joint regressor fits)."""
    return Blueprint(build=model_fn, mesh=template_mesh())


def one_step_checkpoint(out, model: str = "standin_plain", on: Blueprint | None = None):
    """``out / "latest.pt"`` of one training step of the stand-in ``model`` (width 4, 16 px) on
    :class:`BarData`, built with blueprint ``on`` (default :func:`blueprint`)."""
    from eqhand.presets import TrainConfig
    from eqhand.train import train

    cfg = TrainConfig(model=model, model_overrides={"width": 4}, epochs=1, batch_size=4, lr=1e-2,
                      image_size=16, val_split=None, max_steps=1, preset="test")
    train(cfg, out_dir=out, train_set=BarData(4), blueprint=on or blueprint(), progress=False)
    return out / "latest.pt"
