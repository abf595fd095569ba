"""What the checkpoint checksum costs (issue 21): save and load of a paper-size checkpoint with and
without it, side by side in one process.

The checkpoint is the one ``eqhand train --preset paper`` writes after an Adam step: the model
built at the ``paper`` size (Table 3's sizes), its Adam state and the RNG states. Four sides:

* ``save``: :func:`eqhand.checkpoint.atomic_torch_save` of the payload without its digest
  (``torch.save`` to a temporary file, fsync, rename);
* ``save+digest``: the digest computed (:func:`eqhand.checksum.digest_of`), then the same save;
* ``load``: ``torch.load(weights_only=True)`` plus the structure check, without verifying;
* ``load+verify``: :func:`eqhand.checkpoint.load_checkpoint` (the same, plus the verification).

Ratios ``save+digest / save`` and ``load+verify / load`` go into the record (CPU time of the
process: on the shared machine the wall time adds the waiting for a core). ``EQHAND_BENCH_MODEL``
picks the model (default ``emlp``; ``mlp`` is the 293 M-parameter baseline, a 3.5 GB checkpoint).

``python benchmarks/test_bench_checksum.py [emlp|mlp]`` prints the same figures as JSON.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_record import side_by_side  # noqa: E402


def paper_checkpoint(model_name: str) -> dict:
    """The payload ``eqhand train --preset paper --model NAME`` saves after one Adam step."""
    import torch

    from eqhand import checkpoint as ck
    from eqhand.blueprint import default_blueprint
    from eqhand.presets import get_preset
    from eqhand.train import model_config_of

    cfg = get_preset("paper", model_name)
    mcfg = model_config_of(cfg)
    bp = default_blueprint()
    torch.manual_seed(0)
    model = bp.build(mcfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    for p in model.parameters():  # one step with a stand-in gradient: Adam's state gets its full size
        p.grad = torch.randn_like(p) * 1e-3
    opt.step()
    return ck.make_checkpoint(model=model, model_config=mcfg, topology_hash=bp.mesh.topology_hash, epoch=1,
                              global_step=1, optimizer=opt, train_config=cfg.to_dict())


def measure(model_name: str = "emlp", rounds: int = 5) -> dict:
    from eqhand import checkpoint as ck
    from eqhand.checksum import DIGEST_KEY, digest_of, leaves

    payload = paper_checkpoint(model_name)
    bare = {k: v for k, v in payload.items() if k != DIGEST_KEY}
    tmp = Path(tempfile.mkdtemp(prefix="eqhand-bench-checksum-"))
    plain, verified = tmp / "plain.pt", tmp / "verified.pt"
    ck.atomic_torch_save(bare, plain)
    ck.atomic_torch_save(payload, verified)

    def load_unverified():
        import torch

        obj = torch.load(plain, map_location="cpu", weights_only=True)
        assert ck.checkpoint_problem(obj) is None

    sides = {
        "save": lambda: ck.atomic_torch_save(bare, tmp / "a.pt"),
        "save+digest": lambda: ck.atomic_torch_save({**bare, DIGEST_KEY: digest_of(bare)}, tmp / "b.pt"),
        "load": load_unverified,
        "load+verify": lambda: ck.load_checkpoint(verified),
    }
    t = side_by_side(sides, rounds=rounds, warmup=1)
    import torch

    n_tensor_bytes = sum(v.numel() * v.element_size() for _, v in leaves(bare) if isinstance(v, torch.Tensor))
    out = {"model": model_name, "file_mb": verified.stat().st_size / 1e6, "tensor_mb": n_tensor_bytes / 1e6,
           "rounds": rounds}
    for k, v in t.items():
        out[f"{k}_cpu_s"], out[f"{k}_wall_s"] = v.cpu_min_s, v.min_s
    out["save_ratio_cpu"] = t["save+digest"].cpu_min_s / t["save"].cpu_min_s
    out["load_ratio_cpu"] = t["load+verify"].cpu_min_s / t["load"].cpu_min_s
    out["save_ratio_wall"] = t["save+digest"].min_s / t["save"].min_s
    out["load_ratio_wall"] = t["load+verify"].min_s / t["load"].min_s
    for p in tmp.iterdir():
        p.unlink()
    tmp.rmdir()
    return out


@pytest.mark.benchmark(group="checksum")
def test_checksum_cost_on_a_paper_size_checkpoint(bench_record):
    name = os.environ.get("EQHAND_BENCH_MODEL", "emlp")
    r = measure(name)
    bench_record.add("checksum", f"paper-{name}", r)
    assert r["file_mb"] > 5  # a paper-size checkpoint, not a stand-in (the ratios are recorded, not asserted)


if __name__ == "__main__":
    import torch

    torch.set_num_threads(int(os.environ.get("EQHAND_BENCH_THREADS", "1")) or torch.get_num_threads())
    print(json.dumps(measure(sys.argv[1] if len(sys.argv) > 1 else "emlp"), indent=1))
