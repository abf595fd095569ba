r"""Left or right from the image: two learnt cues combined so that the answer is exactly flip-odd.

A left hand is the mirror image of a right one (docs/DATA.md), so "left or right" is the XOR of two
things one can see: ``a`` = the palm faces the camera (the lighter palmar skin against the back's
nails and knuckles: unchanged by a mirror) and ``c`` = the thumb lies counter-clockwise of the
wrist-to-middle-finger axis on screen (the sign of the 2D cross product of ``u`` = middle MCP - wrist
and ``w`` = index MCP - little MCP: a mirror flips it). For a right hand ``u x w`` points out of the
back, so ``palm faces camera = c`` for a right hand and ``= not c`` for a left one: ``left = a XOR c``.

A plain CNN ``g: (B, 3, S, S) -> (B, 2)`` gives the two logits per view. With ``r`` the quarter turn
and ``m`` the left-right flip, the symmetrised logits are

.. math:: A(x) = \tfrac{1}{8} \sum_{k=0}^{3} \big( g_a(r^k x) + g_a(r^k m x) \big), \qquad
          C(x) = \tfrac{1}{8} \sum_{k=0}^{3} \big( g_c(r^k x) - g_c(r^k m x) \big),

and, with ``P(a) = \sigma(A)``, ``P(c) = \sigma(C)`` taken as independent,
``2 P(\text{left}) - 1 = -\tanh(A/2) \tanh(C/2)``; the score ``s = 2\,\mathrm{atanh}(2P - 1)``.
Exactly (the eight images are the same set in another order; a flip swaps the two sums):

.. math:: A(m x) = A(x), \qquad C(m x) = -C(x), \qquad s(m x) = -s(x), \qquad s(r x) = s(x) \text{ (to rounding)},

so a photo turned by 90 degrees gets the same answer and confidence, and the mirrored photo (the
other hand) the opposite answer with the same confidence. Odd multiples of 45 degrees are learnt,
not built in: ``g`` is trained on hands at every in-plane angle.

**Training** (:func:`train_classifier`): the generator's hands (synthetic dataset folders of
``eqhand data synth``, either world); both labels come from the sample's camera-frame joints
(:func:`labels_of`), so no flag is needed on disk. Each step draws a flip (which flips ``c``), a
quarter turn and an in-plane turn of up to 45 degrees per sample, and mild photometric jitter
(:mod:`eqhand.augment`); Adam, binary cross-entropy on ``a`` (the mean of ``g_a`` over an image and
its mirror image) and on ``c`` (the flip-odd part ``(g_c(x) - g_c(m x)) / 2``). A single logit
trained on "left" directly (the first design) stayed at chance: left is a product of a texture cue
and a geometric cue, which the pooled features' linear head could not form.

**Shipped weights**: ``handedness_classifier.pt`` beside this module (float32) with its provenance
in ``handedness_classifier.json`` (the command that made them, the data, the measured accuracy, the
weights' SHA-256, checked on load). :func:`load_classifier` reads them with
``torch.load(weights_only=True)``; ``python -m eqhand.handedness_classifier train ...`` makes them again.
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

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from eqhand.hand.handedness import HAND_NAMES, chirality

__all__ = ["HandednessNet", "HandDecision", "ClassifiedHand", "WEIGHTS", "PROVENANCE", "INPUT_SIZE", "load_classifier",
           "classify_hand", "symmetric_score", "labels_of", "train_classifier", "accuracy", "main"]

HERE = Path(__file__).resolve().parent
WEIGHTS = HERE / "handedness_classifier.pt"
PROVENANCE = HERE / "handedness_classifier.json"
INPUT_SIZE = 64
FORMAT = "eqhand-handedness/2"


class HandednessNet(nn.Module):
    """``g``: a 5x5 stride-2 conv and ``blocks - 1`` 3x3 conv blocks (w-2w-4w-4w-... channels, 2x2 max pools
    between them) -> mean and max pool -> a two-layer head -> two logits per image: ``[a, c]`` (palm
    toward the camera, thumb counter-clockwise). ``blocks=5`` sees the whole 64 px image in every unit."""

    def __init__(self, width: int = 16, blocks: int = 4) -> None:
        super().__init__()
        w, nb = int(width), int(blocks)
        chans = [3, w, 2 * w] + [4 * w] * (nb - 2)
        layers: list[nn.Module] = []
        for i in range(nb):
            k, stride = (5, 2) if i == 0 else (3, 1)
            layers += [nn.Conv2d(chans[i], chans[i + 1], k, stride=stride, padding=k // 2, bias=False),
                       nn.BatchNorm2d(chans[i + 1]), nn.ReLU(inplace=True)]
            if 1 <= i < nb - 1:
                layers.append(nn.MaxPool2d(2))
        self.features = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Linear(2 * chans[-1], 32), nn.ReLU(inplace=True), nn.Linear(32, 2))
        self.width, self.blocks = w, nb

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.features(x)
        return self.head(torch.cat([f.mean(dim=(-2, -1)), f.amax(dim=(-2, -1))], dim=1))


def _to_input(images: torch.Tensor) -> torch.Tensor:
    from eqhand.data.resize import resize_images

    if images.ndim == 3:
        images = images[None]
    if images.ndim != 4 or images.shape[1] != 3 or images.shape[-1] != images.shape[-2]:
        raise ValueError(f"handedness: expected square RGB images (B, 3, H, H) in [0, 1], got {tuple(images.shape)}")
    return resize_images(images.float(), INPUT_SIZE)


def _odd(f, x: torch.Tensor) -> torch.Tensor:
    """``f`` applied as an exactly odd function: ``sign(x) f(|x|)``."""
    return torch.sign(x) * f(x.abs())


def cue_logits(g: nn.Module, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(A, C)`` of the module docstring, each ``(B,)``: the symmetrised palm and thumb-side logits."""
    x = _to_input(images)
    views = [torch.rot90(x, k, dims=(-2, -1)) for k in range(4)]
    flipped = [torch.rot90(torch.flip(x, dims=(-1,)), k, dims=(-2, -1)) for k in range(4)]
    out = g(torch.cat(views + flipped)).reshape(8, x.shape[0], 2)
    plain, mirror = out[:4].sum(0), out[4:].sum(0)
    return (plain[:, 0] + mirror[:, 0]) / 8.0, (plain[:, 1] - mirror[:, 1]) / 8.0


def symmetric_score(g: nn.Module, images: torch.Tensor) -> torch.Tensor:
    """``s(x)`` of the module docstring, ``(B,)``: the logit of "left"; exactly odd under the flip."""
    a, c = cue_logits(g, images)
    t = -torch.tanh(a / 2) * _odd(torch.tanh, c / 2)  # 2 P(left) - 1
    return 2.0 * _odd(lambda v: torch.atanh(v.clamp(max=1 - 1e-7)), t)


def labels_of(joints3d) -> tuple[float, float, float]:
    """``(left, a, c)`` in {0, 1} from camera-frame joints ``(21, 3)``: left by :func:`chirality`,
    ``c`` = the on-screen cross product of ``u`` and ``w`` is positive, ``a = left XOR c``."""
    j = np.asarray(joints3d, dtype=np.float64)
    u, w = j[9, :2] - j[0, :2], j[5, :2] - j[17, :2]
    left = float(chirality(j) < 0)
    c = float(u[0] * w[1] - u[1] * w[0] > 0)
    return left, float(left != c), c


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
    """The trained ``g`` (eval mode, CPU) from ``path`` (default: the shipped :data:`WEIGHTS`); the bytes are
    checked against the SHA-256 in the provenance JSON beside them, when there is one."""
    p = Path(path) if path is not None else WEIGHTS
    key = str(p.resolve())
    if key in _CACHE:
        return _CACHE[key]
    if not p.is_file():
        raise FileNotFoundError(f"handedness classifier weights not found at {p}; make them with "
                                f"`python -m eqhand.handedness_classifier train --data DIR ... --out {p}`, "
                                f"or pass --hand left/right")
    data = p.read_bytes()
    prov = p.with_suffix(".json")
    if prov.is_file():
        want = json.loads(prov.read_text()).get("weights_sha256")
        got = hashlib.sha256(data).hexdigest()
        if want is not None and want != got:
            raise ValueError(f"{p}: SHA-256 {got[:16]}... does not match {want[:16]}... recorded in {prov.name}; "
                             f"the file is damaged: restore it from the repository, or pass --hand left/right")
    import io

    state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{p} is not an eqhand handedness classifier: expected format {FORMAT!r}, found "
                         f"{state.get('format') if isinstance(state, dict) else type(state).__name__!r}; "
                         f"retrain it with `python -m eqhand.handedness_classifier train`")
    g = HandednessNet(int(state["width"]), int(state.get("blocks", 4)))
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
    """Images at :data:`INPUT_SIZE` and labels ``(n, 3)`` (:func:`labels_of`) of dataset split folders."""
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
            ys.append(labels_of(s["joints3d"].numpy()))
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
    """A flip (``left`` and ``c`` flip, ``a`` stays), a quarter turn, an in-plane turn within +-45 degrees
    (the labels stay) and mild jitter, per sample."""
    from eqhand.augment import Augment, augment_images

    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], torch.flip(x, dims=(-1,)), x)
    y = y.clone()
    y[:, 0] = torch.where(flip, 1.0 - y[:, 0], y[:, 0])
    y[:, 2] = torch.where(flip, 1.0 - y[:, 2], y[:, 2])
    k = torch.randint(0, 4, (b,), generator=gen)
    x = torch.stack([torch.rot90(xi, int(ki), dims=(-2, -1)) for xi, ki in zip(x, k)])
    x = _turn(x, 90.0 * (torch.rand(b, generator=gen) - 0.5))
    # mild photometric jitter only: the palm's lighter skin against the back's is the palm cue (docs/DATA.md)
    aug = Augment(brightness=0.15, contrast=0.15, noise=0.02, scale=0.1, translate=0.08)
    return augment_images(x, aug, gen), y


def train_classifier(x: torch.Tensor, y: torch.Tensor, *, epochs: int = 15, batch_size: int = 32, lr: float = 3e-3,
                     seed: int = 0, width: int = 16, log=print, val: tuple[torch.Tensor, torch.Tensor] | None = None,
                     init: nn.Module | None = None, blocks: int = 4) -> nn.Module:
    """Train ``g`` on images ``x (n, 3, 64, 64)`` with labels ``y (n, 3)`` (:func:`labels_of`); module docstring.
    Adam, one cycle of the rate over all steps; ``val`` (images, labels) is scored every 2 epochs;
    ``init``: a network to continue from (a second stage) instead of a fresh one."""
    torch.manual_seed(seed)
    g = HandednessNet(width, blocks)
    if init is not None:
        g.load_state_dict(init.state_dict())
    opt = torch.optim.Adam(g.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * math.ceil(len(x) / batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.15)
    gen = torch.Generator().manual_seed(seed + 1)
    g.train()
    for epoch in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        total, n, t0 = 0.0, 0, time.perf_counter()
        for i in range(0, len(x), batch_size):
            idx = perm[i:i + batch_size]
            xb, yb = _training_batch(x[idx], y[idx], gen)
            out = g(torch.cat([xb, torch.flip(xb, dims=(-1,))])).reshape(2, len(idx), 2)
            a, c = (out[0, :, 0] + out[1, :, 0]) / 2, (out[0, :, 1] - out[1, :, 1]) / 2
            loss = F.binary_cross_entropy_with_logits(a, yb[:, 1]) + F.binary_cross_entropy_with_logits(c, yb[:, 2])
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
    """Share of ``x`` whose symmetrised decision matches the label (``y (n,)`` or ``(n, 3)``: 1 = left)."""
    g.eval()
    left = y[:, 0] if y.ndim == 2 else y
    right = 0
    for i in range(0, len(x), batch_size):
        right += int(((symmetric_score(g, x[i:i + batch_size]) > 0).float() == left[i:i + batch_size]).sum())
    return right / len(x)


def save_classifier(g: HandednessNet, path: Path, provenance: dict) -> None:
    """Weights (``torch.save`` of tensors and plain values) and the provenance JSON beside them, atomically."""
    import io

    from eqcheck.util.atomic import atomic_write_bytes, atomic_write_text

    buf = io.BytesIO()
    torch.save({"format": FORMAT, "width": g.width, "blocks": g.blocks, "state_dict": g.state_dict()}, buf)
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
    t.add_argument("--lr", type=float, default=3e-3, help="the one cycle's peak learning rate")
    t.add_argument("--blocks", type=int, default=4, help="conv blocks (5: every unit sees the whole image)")
    t.add_argument("--init", type=Path, help="weights to continue from (a first stage's --out)")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    x, y, names = _labelled_images(a.data)
    vx, vy, vnames = _labelled_images(a.val)
    print(f"training on {len(x)} hands ({int(y[:, 0].sum())} left): {names}", flush=True)
    t0 = time.perf_counter()
    init = load_classifier(a.init) if a.init else None
    g = train_classifier(x, y, epochs=a.epochs, seed=a.seed, lr=a.lr, log=lambda m: print(m, flush=True), val=(vx, vy),
                         width=init.width if init is not None else 16, init=init,
                         blocks=init.blocks if init is not None else a.blocks)
    acc_val, acc_mirror = accuracy(g, vx, vy), accuracy(g, torch.flip(vx, dims=(-1,)), 1 - vy[:, 0])
    print(f"validation accuracy {acc_val:.4f} on {len(vx)} hands ({int(vy[:, 0].sum())} left), mirrored {acc_mirror:.4f}")
    save_classifier(g, a.out, {
        "command": "python -m eqhand.handedness_classifier " + " ".join(sys.argv[1:] if argv is None else argv),
        "train": names, "val": vnames, "epochs": a.epochs, "seed": a.seed, "lr": a.lr, "blocks": g.blocks,
        "init": None if a.init is None else {"path": str(a.init), "sha256": hashlib.sha256(a.init.read_bytes()).hexdigest()}, "train_s": round(time.perf_counter() - t0, 1),
        "val_accuracy": acc_val, "val_mirrored_accuracy": acc_mirror, "torch": torch.__version__})
    return 0


if __name__ == "__main__":
    sys.exit(main())
