"""DDP: two gloo CPU processes train the same steps as one process, to the same weights.

The identity (eqhand.distributed): a global batch of 4 split into 2 local batches of 2, losses
averaged per rank and gradients averaged over ranks, gives the single-process update. The model
has no BatchNorm and no dropout (both would legitimately differ per rank).
"""

import dataclasses
import os

import pytest
import torch
import torch.multiprocessing as mp

from eqhand.distributed import DistContext, init_process_group, local_batch_size, make_sampler, shutdown
from eqhand.presets import TrainConfig
from eqhand.train import train
from training_standins import BarData, blueprint, model_fn

pytestmark = pytest.mark.ddp

CFG = TrainConfig(model="standin_plain", model_preset="small", model_overrides={"width": 4}, epochs=1,
                  batch_size=4, lr=1e-2, image_size=16, val_split=None, max_steps=2, seed=3, preset="test")


def _run(out, ctx):
    return train(CFG, out_dir=out, train_set=BarData(8), blueprint=blueprint(), ctx=ctx,
                 progress=False)


def _worker(rank, world, tmp):
    torch.set_num_threads(1)
    ctx = init_process_group(rank, world, f"file://{tmp}/rendezvous", device="cpu", timeout_s=120)
    try:
        res = _run(os.path.join(tmp, "ddp"), ctx)
        torch.save({"state": res.model.state_dict(), "history": res.history}, os.path.join(tmp, f"rank{rank}.pt"))
    finally:
        shutdown(ctx)


def test_two_processes_match_one(tmp_path):
    mp.spawn(_worker, args=(2, str(tmp_path)), nprocs=2, join=True)
    single = _run(tmp_path / "single", DistContext())
    r0 = torch.load(tmp_path / "rank0.pt", weights_only=True)
    r1 = torch.load(tmp_path / "rank1.pt", weights_only=True)
    for k, v in single.model.state_dict().items():
        torch.testing.assert_close(r0["state"][k], r1["state"][k], rtol=0, atol=0)  # ranks stay in sync
        torch.testing.assert_close(r0["state"][k], v, rtol=1e-5, atol=1e-6)      # and equal one process
    # the model moved: the comparison is not trivially between two untrained copies
    init = model_fn({"name": "standin_plain", "overrides": {"width": 4}})
    assert any((v - init.state_dict()[k]).abs().max() > 1e-4 for k, v in single.model.state_dict().items())
    # rank 0 logged (the all-reduced mean loss equals the single-process one); rank 1 did not
    assert len(r0["history"]) == 1 and r1["history"] == []
    assert r0["history"][0]["loss"] == pytest.approx(single.history[0]["loss"], rel=1e-5)
    assert r0["history"][0]["samples"] == single.history[0]["samples"] == 8
    assert (tmp_path / "ddp" / "latest.pt").is_file()
    # negative control: local batches of 2 stepped on their own (no gradient averaging) give other weights
    alone = train(dataclasses.replace(CFG, batch_size=2), out_dir=tmp_path / "alone", train_set=BarData(8),
                  blueprint=blueprint(), ctx=DistContext(),
                  progress=False)
    assert max((alone.model.state_dict()[k] - v).abs().max() for k, v in r0["state"].items()) > 1e-3


def test_sampler_deals_the_single_process_batches():
    data = BarData(10)
    one = make_sampler(data, DistContext(), seed=0)
    two = [make_sampler(data, DistContext(rank=r, world_size=2), seed=0) for r in range(2)]
    for s in (one, *two):
        s.set_epoch(4)
    order = list(one)
    dealt = [list(s) for s in two]
    assert sorted(dealt[0] + dealt[1]) == sorted(order)
    assert dealt[0] == order[0::2] and dealt[1] == order[1::2]
    with pytest.raises(ValueError, match="not divisible by the 3 DDP ranks"):
        local_batch_size(8, DistContext(world_size=3))


TORCHRUN_SCRIPT = """
import os, sys
sys.path.insert(0, {testdir!r})
import torch
from eqhand.distributed import init_from_env, shutdown
from test_distributed import _run
torch.set_num_threads(1)
ctx = init_from_env(device="cpu")
assert ctx.world_size == 2 and ctx.backend == "gloo", ctx
try:
    res = _run(os.path.join({tmp!r}, "ddp"), ctx)
    torch.save({{"state": res.model.state_dict()}}, os.path.join({tmp!r}, f"rank{{ctx.rank}}.pt"))
finally:
    shutdown(ctx)
"""


@pytest.mark.slow
def test_torchrun_launch_matches_one_process(tmp_path):
    """The torchrun path (env:// rendezvous from RANK/WORLD_SIZE/MASTER_*), in a subprocess."""
    import subprocess
    import sys

    script = tmp_path / "worker.py"
    script.write_text(TORCHRUN_SCRIPT.format(testdir=os.path.dirname(__file__), tmp=str(tmp_path)))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node=2",
                           str(script)], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    single = _run(tmp_path / "single", DistContext())
    r0 = torch.load(tmp_path / "rank0.pt", weights_only=True)["state"]
    for k, v in single.model.state_dict().items():
        torch.testing.assert_close(r0[k], v, rtol=1e-5, atol=1e-6)
