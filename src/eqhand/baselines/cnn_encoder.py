r"""The baselines' encoder: a conventional CNN with MLP layers at its end (Table 3's "Encoder").

The convolutional part mirrors the equivariant encoder's layout with ordinary convolutions: a stem
``Conv -> BatchNorm -> ReLU``, ``num_blocks`` residual blocks ``x -> relu(x + bn(conv(relu(bn(conv(x))))))``
each followed by a 2x2 max pool, and a final convolution (kernel 5, padding 2). The feature map
is flattened and passed through fully connected layers, as the paper's baselines do "to maintain
similarity with previous work"; these layers hold almost all of the 235.73 M parameters.

No symmetry is built in: ``E(rot90(x)) != E(x)`` in general (the baselines' rotation error is
measured in the tests and property suites to show that the checks discriminate).

Shapes: ``(B, 3, H, W)`` with ``H == W == image_size`` (the flatten layer fixes the size) ->
``(B, latent)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from eqhand.image_batch import check_image
from eqhand.errors import UsageError

__all__ = ["CNNEncoder", "mlp"]


def mlp(in_features: int, widths: Sequence[int], out_features: int, *, final_activation: bool = False) -> nn.Sequential:
    """``Linear -> ReLU`` for each hidden width, then ``Linear(out_features)`` (ReLU too if asked)."""
    layers: list[nn.Module] = []
    for w in (*widths, out_features):
        layers += [nn.Linear(in_features, w), nn.ReLU()]
        in_features = w
    if not final_activation:
        layers.pop()
    return nn.Sequential(*layers)


class _Residual(nn.Module):
    def __init__(self, channels: int, kernel_size: int) -> None:
        super().__init__()
        pad = kernel_size // 2
        self.body = nn.Sequential(
            nn.Conv2d(channels, channels, kernel_size, padding=pad),
            nn.BatchNorm2d(channels),
            nn.ReLU(),
            nn.Conv2d(channels, channels, kernel_size, padding=pad),
            nn.BatchNorm2d(channels),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x + self.body(x))


class CNNEncoder(nn.Module):
    """Conventional CNN + MLP head: ``(B, 3, image_size, image_size) -> (B, latent)``.

    **Arguments:**

    - ``image_size``: the square input side (a multiple of ``2**num_blocks``); fixes the flatten size.
    - ``channels``: convolution channels (64, as the equivariant encoder's 8 fields x 8).
    - ``num_blocks``, ``kernel_size``: as the equivariant encoder (5 and 5).
    - ``mlp_widths``: hidden widths of the fully connected head; ``latent``: its output size.
    """

    def __init__(
        self,
        image_size: int = 256,
        channels: int = 64,
        *,
        num_blocks: int = 5,
        kernel_size: int = 5,
        mlp_widths: Sequence[int] = (16384, 8192),
        latent: int = 4096,
    ) -> None:
        super().__init__()
        self.multiple = 2**num_blocks
        if not isinstance(image_size, int) or image_size < self.multiple or image_size % self.multiple:
            raise UsageError(f"`image_size` must be a positive multiple of 2**num_blocks = {self.multiple}, got {image_size!r}")
        if kernel_size % 2 == 0:
            raise UsageError(f"`kernel_size` must be odd (padding kernel_size // 2 keeps the size), got {kernel_size}")
        self.image_size, self.latent = image_size, latent
        pad = kernel_size // 2
        layers: list[nn.Module] = [nn.Conv2d(3, channels, kernel_size, padding=pad), nn.BatchNorm2d(channels), nn.ReLU()]
        for _ in range(num_blocks):
            layers += [_Residual(channels, kernel_size), nn.MaxPool2d(2)]
        layers.append(nn.Conv2d(channels, channels, kernel_size, padding=pad))
        self.conv = nn.Sequential(*layers)
        side = image_size // self.multiple
        self.head = mlp(channels * side * side, mlp_widths, latent, final_activation=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_image(x, multiple=self.multiple)
        if x.shape[-1] != self.image_size:
            raise UsageError(
                f"this CNN encoder was built for {self.image_size}x{self.image_size} images (its MLP head "
                f"fixes the size), got {tuple(x.shape)}; build the model with image_size={x.shape[-1]}"
            )
        return self.head(self.conv(x).flatten(1))
