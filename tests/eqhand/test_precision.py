"""eqhand.precision: the CPU's bf16 flags decide ``auto``; the records a checkpoint keeps; autocast
only for ``bf16``."""

from __future__ import annotations

import pytest
import torch

from eqhand.errors import UsageError
from eqhand.precision import (autocast, cpu_bf16, describe, precision_record, resolve_precision,
                              resumed_precision)


def cpuinfo(tmp_path, flags: str):
    p = tmp_path / "cpuinfo"
    p.write_text(f"processor\t: 0\nmodel name\t: Some CPU\nflags\t\t: fpu sse2 avx avx2 fma {flags}\n\n")
    return p


@pytest.mark.parametrize("flag", ["avx512_bf16", "amx_bf16"])
def test_auto_is_bf16_where_the_cpu_lists_a_bf16_flag(tmp_path, flag):
    info = cpuinfo(tmp_path, f"avx512f {flag}")
    assert cpu_bf16(info) == (True, f"CPU flags {flag}")
    assert resolve_precision("auto", "cpu", cpuinfo=info)[0] == "bf16"


def test_auto_is_fp32_without_the_flags_and_says_why(tmp_path):
    info = cpuinfo(tmp_path, "avx512f avx512_vnni")
    used, why = resolve_precision("auto", "cpu", cpuinfo=info)
    assert used == "fp32" and "avx512_bf16" in why and "amx_bf16" in why
    assert cpu_bf16(tmp_path / "missing")[0] is False


def test_asked_precisions_are_kept_and_unknown_ones_refused(tmp_path):
    info = cpuinfo(tmp_path, "")
    assert resolve_precision("bf16", cpuinfo=info) == ("bf16", "asked for")
    assert resolve_precision("fp32", cpuinfo=info) == ("fp32", "asked for")
    with pytest.raises(UsageError, match="expected one of auto, bf16, fp32, found 'fp16'"):
        resolve_precision("fp16")


def test_records_and_resume():
    rec = precision_record("bf16")
    assert rec == {"asked": "bf16", "used": "bf16", "reason": "asked for"}
    assert describe(rec) == "precision bf16"
    assert describe({"asked": "auto", "used": "fp32", "reason": "r"}) == "precision auto -> fp32 (r)"
    assert resumed_precision(rec) == rec
    assert resumed_precision(None)["used"] == "fp32"  # a run from before the option trained in float32
    with pytest.raises(UsageError, match="used = bf16 or fp32"):
        resumed_precision({"used": "half"})


def test_autocast_only_for_bf16():
    a, b = torch.randn(4, 4), torch.randn(4, 4)
    with autocast("bf16"):
        assert (a @ b).dtype == torch.bfloat16
    with autocast("fp32"):
        assert (a @ b).dtype == torch.float32
    with pytest.raises(ValueError, match="resolved precision"):
        with autocast("auto"):
            pass
