"""Test support: the real-photo protocol (``eqhand real``) on a tiny set in Ge et al.'s public layout.

14 photos written by tests/eqhand/data/ge2019_fixture.py (12 to fine-tune, 2 to evaluate; joints only,
left hands like the real set), a pre-training world of 4 hands, 32 px images and one or two optimiser
steps per run: the protocol's every part runs in seconds, its numbers mean nothing.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data"))
from ge2019_fixture import write_ge2019_fixture  # noqa: E402

from eqhand.apps.real import RealSettings  # noqa: E402

TINY = {"epochs": 1, "max_steps": 1, "batch_size": 4, "image_size": 32}


def tiny_settings(root: Path, **kw) -> RealSettings:
    """Settings of the tiny protocol under ``root`` (the photos are written on first use)."""
    real = root / "real"
    if not real.is_dir():
        real.mkdir(parents=True)
        write_ge2019_fixture(real, n=14, meshes=False, left=True)
    base = dict(data=real, runs=root / "runs", out=root / "reports", synth=root / "synth", synth_hands=4, synth_val=1,
                pretrain_overrides=dict(TINY), finetune_overrides={**TINY, "epochs": 2, "max_steps": 2}, threads=1,
                progress=False)
    base.update(kw)
    return RealSettings(**base)
