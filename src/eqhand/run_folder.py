"""A training run's folder ``OUT``: refused when it holds another run, claimed, cleaned, repaired.

``OUT`` holds ``log.jsonl``, ``curves.png``, ``latest.pt`` and ``best.pt`` (:mod:`eqhand.train`).
The rules it keeps: a new run never replaces a run (``latest.pt``) it was not asked to resume or
overwrite, nor a log, plot or checkpoint that ``eqhand train`` did not write
(:class:`eqhand.outputs.OutputFolder`); the debris of killed atomic writes is removed before
writing; after a resume ``best.pt`` holds the epoch ``latest.pt`` records as the best, where the
weights still exist (:func:`repair_best`).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from eqcheck.util.atomic import atomic_write_bytes
from eqhand import checkpoint as ckpt_io
from eqhand.errors import OutputExistsError
from eqhand.outputs import OutputFolder
from eqhand.run_log import LOG_NAME, PLOT_NAME

__all__ = ["RUN_FILES", "claim_run_folder", "note_config_changes", "refuse_other_run", "repair_best",
           "unclaim_new_folder"]

#: The files a training run writes into its folder.
RUN_FILES = (LOG_NAME, PLOT_NAME, ckpt_io.LATEST, ckpt_io.BEST)


def refuse_other_run(out: Path, *, resume: bool, overwrite: bool) -> None:
    """:class:`eqhand.errors.OutputExistsError` when ``out`` holds a run that is neither resumed nor overwritten."""
    latest = out / ckpt_io.LATEST
    if latest.exists() and not resume and not overwrite:
        raise OutputExistsError(f"{out} already holds a training run ({latest}); pass resume=True (--resume) to "
                                f"continue it, overwrite=True (--overwrite) to start again, or another out_dir")


def claim_run_folder(out: Path, *, resume: bool, overwrite: bool) -> None:
    """Create or claim ``out`` (a file or an unwritable path is refused), remove killed writes' debris,
    and, when a run is overwritten, its ``best.pt`` (the old run's best must not outlive it)."""
    folder = OutputFolder(out, "train", force=overwrite, option="--out")
    if not (out / ckpt_io.LATEST).exists():  # a new run never replaces a log, plot or best.pt eqhand train did not write
        folder.claim(list(RUN_FILES))
    ckpt_io.clean_temporaries(out, RUN_FILES)
    if overwrite and not resume:
        (out / ckpt_io.BEST).unlink(missing_ok=True)


def unclaim_new_folder(out: Path) -> None:
    """Undo :func:`claim_run_folder` on a folder it created: its record, then the folder if empty."""
    (out / ".eqhand-train.json").unlink(missing_ok=True)
    if not any(out.iterdir()):
        out.rmdir()


def repair_best(latest_ck: Mapping[str, Any], latest: Path, best_path: Path) -> None:
    """Make ``best.pt`` hold the epoch ``latest.pt`` records as the best, where that can be done.

    A run killed between the two writes of an older eqhand (latest first) left ``best.pt`` one
    improvement behind; when the recorded best is latest's own epoch, latest.pt is copied over it.
    """
    record = latest_ck.get("best") or {}
    want = record.get("epoch")
    if want is None:
        return
    try:
        have = ckpt_io.load_checkpoint(best_path)["epoch"] if best_path.is_file() else None
    except ckpt_io.CheckpointError:
        have = None
    if have == want or (have is not None and have > latest_ck["epoch"]):
        return  # consistent, or ahead from a crash after the best write (the epoch is repeated)
    if want == latest_ck["epoch"]:
        atomic_write_bytes(best_path, latest.read_bytes())
        print(f"eqhand train: repaired {best_path}: it held epoch {have}, the best is epoch {want}", file=sys.stderr)
    else:
        print(f"eqhand train: warning: {best_path} holds epoch {have} but the best was epoch {want}, whose weights "
              f"are lost; it is replaced at the next improvement", file=sys.stderr)


def note_config_changes(saved: Mapping[str, Any], now: Mapping[str, Any]) -> None:
    """Print the settings a resumed run changes (``saved``: the checkpoint's ``train_config``)."""
    changed = [f"{k}: {saved.get(k)!r} -> {now[k]!r}" for k in now if k in saved and saved[k] != now[k]]
    if changed:
        print("eqhand train: resuming with changed settings: " + "; ".join(changed), file=sys.stderr)
