r"""Left or right from the image: a small CNN made exactly flip-odd and quarter-turn invariant.

A plain CNN ``g: (B, 3, S, S) -> (B,)`` (logits, "left" positive) is symmetrised over the dihedral
group of the square: with ``r`` the quarter turn and ``m`` the left-right flip,

.. math:: s(x) = \tfrac{1}{8} \sum_{k=0}^{3} \big( g(r^k x) - g(r^k m x) \big), \qquad
          P(\text{left} \mid x) = \sigma(s(x)),

which satisfies, exactly (the eight images are the same set in another order; a flip swaps the two
sums):

.. math:: s(r x) = s(x), \qquad s(m x) = -s(x),

so a photo turned by 90 degrees gets the same answer and confidence, and the mirrored photo (the
other hand, docs/DATA.md) the opposite answer with the same confidence. Odd multiples of 45 degrees
are learnt, not built in: ``g`` is trained on hands at every in-plane angle.

**Training** (:func:`train_classifier`): the generator's hands (synthetic dataset folders of
``eqhand data synth``, either world); the label is the chirality of the sample's joints
(:func:`eqhand.hand.handedness.chirality`), so no flag is needed on disk. Each step draws a random
quarter turn, a flip (which flips the label) and an in-plane turn of up to 45 degrees per sample, and
photometric jitter (:mod:`eqhand.augment`); Adam, binary cross-entropy on the flip-odd part
``(g(x) - g(m x)) / 2`` (what an image and its mirror image share cancels out of the gradient; the
prediction's ``s`` is its average over the four quarter turns).

**Shipped weights**: ``handedness_classifier.pt`` beside this module (about 250 KB, float32) with its
provenance in ``handedness_classifier.json`` (the command that made them, the data, the measured
accuracy). :func:`load_classifier` reads them with ``torch.load(weights_only=True)``;
``python -m eqhand.handedness_classifier train ...`` makes them again (deterministic on one machine).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from eqhand.hand.handedness import HAND_NAMES, chirality

__all__ = ["HandednessNet", "HandDecision", "ClassifiedHand", "WEIGHTS", "PROVENANCE", "INPUT_SIZE", "load_classifier",
           "classify_hand", "symmetric_score", "train_classifier", "accuracy", "main"]

HERE = Path(__file__).resolve().parent
WEIGHTS = HERE / "handedness_classifier.pt"
PROVENANCE = HERE / "handedness_classifier.json"
INPUT_SIZE = 64
FORMAT = "eqhand-handedness/1"


class HandednessNet(nn.Module):
    """``g``: four 3x3/5x5 conv blocks (16-32-64-64 channels) -> mean and max pool -> one logit."""

    def __init__(self, width: int = 16) -> None:
        super().__init__()
        w = int(width)
        chans = [3, w, 2 * w, 4 * w, 4 * w]
        layers: list[nn.Module] = []
        for i in range(4):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(chans[i], chans[i + 1], k, padding=k // 2, bias=False), nn.BatchNorm2d(chans[i + 1]),
                       nn.ReLU(inplace=True)]
            if i < 3:
                layers.append(nn.MaxPool2d(2))
        self.features = nn.Sequential(*layers)
        self.head = nn.Linear(2 * chans[-1], 1)
        self.width = w

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x)
        return self.head(torch.cat([f.mean(dim=(-2, -1)), f.amax(dim=(-2, -1))], dim=1)).squeeze(-1)


def _to_input(images: torch.Tensor) -> torch.Tensor:
    from eqhand.data.resize import resize_images

    if images.ndim == 3:
        images = images[None]
    if images.ndim != 4 or images.shape[1] != 3 or images.shape[-1] != images.shape[-2]:
        raise ValueError(f"handedness: expected square RGB images (B, 3, H, H) in [0, 1], got {tuple(images.shape)}")
    return resize_images(images.float(), INPUT_SIZE)


def symmetric_score(g: nn.Module, images: torch.Tensor) -> torch.Tensor:
    """``s(x)`` of the module docstring, ``(B,)``: positive for a left hand."""
    x = _to_input(images)
    views = [torch.rot90(x, k, dims=(-2, -1)) for k in range(4)]
    flipped = [torch.rot90(torch.flip(x, dims=(-1,)), k, dims=(-2, -1)) for k in range(4)]
    out = g(torch.cat(views + flipped)).reshape(8, x.shape[0])
    return (out[:4].sum(0) - out[4:].sum(0)) / 8.0


@dataclass(frozen=True)
class HandDecision:
    """The classifier's answer for one image: ``hand`` (``"left"``/``"right"``), ``confidence`` in [0.5, 1]."""

    hand: str
    confidence: float
    p_left: float

    @property
    def is_left(self) -> bool:
        return self.hand == "left"


_CACHE: dict[str, nn.Module] = {}


def load_classifier(path: str | Path | None = None) -> nn.Module:
    """The trained ``g`` (eval mode, CPU) from ``path`` (default: the shipped :data:`WEIGHTS`)."""
    p = Path(path) if path is not None else WEIGHTS
    key = str(p.resolve())
    if key in _CACHE:
        return _CACHE[key]
    if not p.is_file():
        raise FileNotFoundError(f"handedness classifier weights not found at {p}; make them with "
                                f"`python -m eqhand.handedness_classifier train --data DIR ... --out {p}`, "
                                f"or pass --hand left/right")
    state = torch.load(p, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{p} is not an eqhand handedness classifier (format {FORMAT!r} expected)")
    g = HandednessNet(int(state["width"]))
    g.load_state_dict(state["state_dict"])
    g.eval()
    _CACHE[key] = g
    return g


@torch.no_grad()
def classify_hand(images: torch.Tensor, classifier: nn.Module | None = None) -> list[HandDecision]:
    """Left or right for each image ``(B, 3, H, H)`` (or one ``(3, H, H)``), float in [0, 1]."""
    g = classifier if classifier is not None else load_classifier()
    was = g.training
    g.eval()
    try:
        p = torch.sigmoid(symmetric_score(g, images.detach().cpu())).double()
    finally:
        g.train(was)
    return [HandDecision(HAND_NAMES[int(v > 0.5)], float(max(v, 1 - v)), float(v)) for v in p.tolist()]


class ClassifiedHand:
    """The :data:`eqhand.inference.Handedness` of ``predict --hand auto``: the classifier decides per image.

    ``hand(images) -> (B,) bool`` (True for left); :attr:`last` keeps the decisions of the last call
    (side, confidence), for the command to print and to write into the joints JSON."""

    def __init__(self, weights: str | Path | None = None) -> None:
        self.classifier = load_classifier(weights)  # missing weights fail here, before any model is built
        self.last: list[HandDecision] = []

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        self.last = classify_hand(images, self.classifier)
        return torch.tensor([d.is_left for d in self.last], dtype=torch.bool, device=images.device)

    def __repr__(self) -> str:
        return "ClassifiedHand()"


def _labelled_images(folders: Sequence[str | Path]) -> tuple[torch.Tensor, torch.Tensor, list[str]]:
    """Images at :data:`INPUT_SIZE` and labels (1 = left, by the joints' chirality) of dataset split folders."""
    from eqhand.data.dataset import SynthDataset
    from eqhand.data.resize import SizeNotDivisible

    xs, ys, names = [], [], []
    for folder in folders:
        try:
            ds = SynthDataset(folder, size=INPUT_SIZE, cache=False)
        except SizeNotDivisible:
            ds = SynthDataset(folder, cache=False)
        for i in range(len(ds)):
            s = ds[i]
            xs.append(_to_input(s["image"])[0])
            ys.append(float(chirality(s["joints3d"].numpy()) < 0))
        names.append(f"{folder} ({len(ds)})")
    return torch.stack(xs), torch.tensor(ys), names


def _turn(x: torch.Tensor, deg: torch.Tensor) -> torch.Tensor:
    """Each image turned counter-clockwise on screen by ``deg`` (bilinear, border padding)."""
    t = torch.deg2rad(deg.double())
    c, s = torch.cos(t), torch.sin(t)
    theta = torch.zeros(x.shape[0], 2, 3, dtype=torch.float64)
    theta[:, 0, 0], theta[:, 0, 1], theta[:, 1, 0], theta[:, 1, 1] = c, s, -s, c
    grid = F.affine_grid(theta.float(), list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)


def _training_batch(x: torch.Tensor, y: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    from eqhand.augment import Augment, augment_images

    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], torch.flip(x, dims=(-1,)), x)
    y = torch.where(flip, 1.0 - y, y)
    k = torch.randint(0, 4, (b,), generator=gen)
    x = torch.stack([torch.rot90(xi, int(ki), dims=(-2, -1)) for xi, ki in zip(x, k)])
    x = _turn(x, 90.0 * (torch.rand(b, generator=gen) - 0.5))
    # mild photometric jitter only: the palm's redder skin against the back's is one of the cues (docs/DATA.md)
    aug = Augment(brightness=0.15, contrast=0.15, noise=0.02, scale=0.1, translate=0.08)
    return augment_images(x, aug, gen), y


def train_classifier(x: torch.Tensor, y: torch.Tensor, *, epochs: int = 15, batch_size: int = 32, lr: float = 2e-3,
                     seed: int = 0, width: int = 16, log=print, val: tuple[torch.Tensor, torch.Tensor] | None = None
                     ) -> nn.Module:
    """Train ``g`` on images ``x (n, 3, 64, 64)`` with labels ``y (n,)`` (1 = left); module docstring.
    Adam, the rate cosine-annealed over all steps; ``val`` (images, labels) is scored every 2 epochs."""
    torch.manual_seed(seed)
    g = HandednessNet(width)
    opt = torch.optim.Adam(g.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * math.ceil(len(x) / batch_size)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
    gen = torch.Generator().manual_seed(seed + 1)
    g.train()
    for epoch in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        total, n, t0 = 0.0, 0, time.perf_counter()
        for i in range(0, len(x), batch_size):
            idx = perm[i:i + batch_size]
            xb, yb = _training_batch(x[idx], y[idx], gen)
            # the flip-odd part of g, as the prediction uses it: what x and its mirror image share cancels
            logit = (g(torch.cat([xb, torch.flip(xb, dims=(-1,))])).reshape(2, len(idx)) * torch.tensor([[1.0], [-1.0]])
                     ).sum(0) / 2
            loss = F.binary_cross_entropy_with_logits(logit, yb)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total, n = total + loss.item() * len(idx), n + len(idx)
        note = ""
        if val is not None and ((epoch + 1) % 2 == 0 or epoch + 1 == epochs):
            note = f", validation accuracy {accuracy(g, *val):.4f}"
            g.train()
        log(f"handedness epoch {epoch + 1}/{epochs}: loss {total / n:.4f} ({time.perf_counter() - t0:.1f} s){note}")
    return g.eval()


@torch.no_grad()
def accuracy(g: nn.Module, x: torch.Tensor, y: torch.Tensor, batch_size: int = 128) -> float:
    """Share of ``x`` whose symmetrised decision matches ``y`` (1 = left)."""
    g.eval()
    right = 0
    for i in range(0, len(x), batch_size):
        right += int(((symmetric_score(g, x[i:i + batch_size]) > 0).float() == y[i:i + batch_size]).sum())
    return right / len(x)


def save_classifier(g: HandednessNet, path: Path, provenance: dict) -> None:
    """Weights (``torch.save`` of tensors and plain values) and the provenance JSON beside them, atomically."""
    import io

    from eqcheck.util.atomic import atomic_write_bytes, atomic_write_text

    buf = io.BytesIO()
    torch.save({"format": FORMAT, "width": g.width, "state_dict": g.state_dict()}, buf)
    data = buf.getvalue()
    atomic_write_bytes(path, data)
    provenance = {**provenance, "format": FORMAT, "weights_sha256": hashlib.sha256(data).hexdigest(),
                  "bytes": len(data), "parameters": sum(p.numel() for p in g.parameters())}
    atomic_write_text(path.with_suffix(".json"), json.dumps(provenance, indent=1) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m eqhand.handedness_classifier",
                                description="Train the left/right classifier on synthetic split folders.")
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--data", nargs="+", required=True, help="training split folders (eqhand data synth .../train)")
    t.add_argument("--val", nargs="+", required=True, help="validation split folders (hands not trained on)")
    t.add_argument("--out", type=Path, default=WEIGHTS)
    t.add_argument("--epochs", type=int, default=15)
    t.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    x, y, names = _labelled_images(a.data)
    vx, vy, vnames = _labelled_images(a.val)
    print(f"training on {len(x)} hands ({int(y.sum())} left): {names}", flush=True)
    t0 = time.perf_counter()
    g = train_classifier(x, y, epochs=a.epochs, seed=a.seed, log=lambda m: print(m, flush=True), val=(vx, vy))
    acc_val, acc_mirror = accuracy(g, vx, vy), accuracy(g, torch.flip(vx, dims=(-1,)), 1 - vy)
    print(f"validation accuracy {acc_val:.4f} on {len(vx)} hands ({int(vy.sum())} left), mirrored {acc_mirror:.4f}")
    save_classifier(g, a.out, {
        "command": "python -m eqhand.handedness_classifier " + " ".join(sys.argv[1:] if argv is None else argv),
        "train": names, "val": vnames, "epochs": a.epochs, "seed": a.seed, "train_s": round(time.perf_counter() - t0, 1),
        "val_accuracy": acc_val, "val_mirrored_accuracy": acc_mirror, "torch": torch.__version__})
    return 0


if __name__ == "__main__":
    sys.exit(main())
