"""Training checkpoints: atomic writes, the latest and the best, exact resume, safe loading.

A checkpoint is one ``torch.save`` file holding only tensors and JSON-able values (dicts, lists,
str, int, float, bool, None), so it loads with ``torch.load(path, weights_only=True)`` and nothing
else: no pickled classes, no code runs on load.

Contents (``FORMAT_VERSION`` 1)::

    format, eqhand_version, epoch (completed epochs), global_step,
    model_config (JSON-able: name, preset, overrides, ...), topology_hash (the mesh's),
    train_config (JSON-able), metrics (the last epoch's), best (the best metric so far),
    model (state_dict), optimizer (state_dict), scheduler (state_dict),
    rng (torch CPU / CUDA, numpy, python random states), extra (JSON-able),
    digest (a SHA-256 of every tensor and value, :mod:`eqhand.checksum`)

Writing goes to a temporary file in the same directory, is flushed and fsynced, then
``os.replace``d over the target: a reader sees the old file or the new one, never half of one.
``restore`` refuses a checkpoint whose model config or mesh topology differs from the model it is
loaded into, and says which field differs.

**Damage.** ``load_checkpoint`` verifies the checksum: a flipped byte anywhere in a tensor or a
value is refused (:class:`CheckpointDamaged`, one line naming the file and the first damaged key),
never loaded. A checkpoint written before the checksum existed (no ``digest`` key) still loads,
with one notice that it cannot be checked. ``resume_checkpoint`` falls back from a damaged
``latest.pt`` to ``best.pt`` only when that one verifies, and says so.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from eqcheck.util.atomic import atomic_open, atomic_write_bytes, temp_file
from eqhand.checksum import DIGEST_KEY, damaged_keys, digest_of, digest_problem
from eqhand.rng_states import rng_state, set_rng_state
from eqhand.errors import EqhandError

__all__ = [
    "FORMAT_VERSION",
    "CheckpointError",
    "CheckpointMismatch",
    "CheckpointDamaged",
    "temp_file",
    "atomic_torch_save",
    "rng_state",
    "set_rng_state",
    "make_checkpoint",
    "save_checkpoint",
    "load_checkpoint",
    "check_compatible",
    "checkpoint_problem",
    "describe_checkpoint",
    "clean_temporaries",
    "restore",
    "resume_checkpoint",
    "LATEST",
    "BEST",
]

FORMAT_VERSION = 1
LATEST = "latest.pt"
BEST = "best.pt"


class CheckpointError(EqhandError, RuntimeError):
    """A checkpoint file is missing, unreadable or not an eqhand checkpoint."""


class CheckpointMismatch(CheckpointError, ValueError):
    """A checkpoint does not fit the model (config, mesh topology or parameter shapes differ)."""


class CheckpointDamaged(CheckpointError):
    """A checkpoint's bytes changed after it was saved: its checksum or its zip's CRC does not match."""


def _jsonable(value: Any, what: str) -> Any:
    """Round-trip through JSON to prove the value is JSON-able (and drop tuples for lists)."""
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{what} must be JSON-able (dict/list/str/int/float/bool/None) to be stored in a "
            f"weights_only checkpoint: {exc}"
        ) from None


def _tensor_bytes(obj: Any) -> int:
    if isinstance(obj, torch.Tensor):
        return obj.numel() * obj.element_size()
    if isinstance(obj, Mapping):
        return sum(_tensor_bytes(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(_tensor_bytes(v) for v in obj)
    return 0


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save(obj, path)`` atomically and fsynced (:mod:`eqcheck.util.atomic`): never a half-written
    file; a full disk is one line naming the device, the file and about the bytes it needed."""
    with atomic_open(path, "wb", fsync=True, size_hint=_tensor_bytes(obj) + 64 * 1024) as fh:
        torch.save(obj, fh)
    return Path(path)


def clean_temporaries(folder: str | os.PathLike, names: tuple[str, ...] = (LATEST, BEST)) -> list[Path]:
    """Delete the temporary files an interrupted atomic write of one of ``names`` left in ``folder``
    (``.NAME.*.tmp``; a user's other hidden files are kept); returns them. Call before writing."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    stale = [p for p in folder.glob(".*.tmp") if p.is_file() and any(p.name.startswith(f".{n}.") for n in names)]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


# ---------------------------------------------------------------------------------------------

def _unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return getattr(model, "module", model) if isinstance(model, torch.nn.parallel.DistributedDataParallel) else model


def make_checkpoint(*, model: torch.nn.Module, model_config: Mapping[str, Any], topology_hash: str,
                    epoch: int, global_step: int = 0, optimizer: torch.optim.Optimizer | None = None,
                    scheduler: Any | None = None, train_config: Mapping[str, Any] | None = None,
                    metrics: Mapping[str, Any] | None = None, best: Mapping[str, Any] | None = None,
                    extra: Mapping[str, Any] | None = None, include_rng: bool = True) -> dict[str, Any]:
    """The checkpoint dict (see the module docstring); tensors are moved to the CPU."""
    from eqhand import __version__

    def cpu(sd: Any) -> Any:
        if isinstance(sd, torch.Tensor):
            return sd.detach().cpu()
        if isinstance(sd, dict):
            return {k: cpu(v) for k, v in sd.items()}
        if isinstance(sd, (list, tuple)):
            return type(sd)(cpu(v) for v in sd)
        return sd

    ckpt = {
        "format": FORMAT_VERSION,
        "eqhand_version": __version__,
        "epoch": int(epoch),
        "global_step": int(global_step),
        "model_config": _jsonable(dict(model_config), "model_config"),
        "topology_hash": str(topology_hash),
        "train_config": _jsonable(dict(train_config or {}), "train_config"),
        "metrics": _jsonable(dict(metrics or {}), "metrics"),
        "best": _jsonable(dict(best or {}), "best"),
        "extra": _jsonable(dict(extra or {}), "extra"),
        "model": cpu(_unwrap(model).state_dict()),
        "optimizer": cpu(optimizer.state_dict()) if optimizer is not None else None,
        "scheduler": scheduler.state_dict() if scheduler is not None else None,
        "rng": rng_state() if include_rng else None,
    }
    ckpt[DIGEST_KEY] = digest_of(ckpt)
    return ckpt


def save_checkpoint(path: str | os.PathLike, **kwargs: Any) -> Path:
    """``atomic_torch_save(make_checkpoint(**kwargs), path)``."""
    return atomic_torch_save(make_checkpoint(**kwargs), path)


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu", *,
                    notice: Any = None) -> dict[str, Any]:
    """Load, validate and verify a checkpoint with ``torch.load(..., weights_only=True)``.

    Raises :class:`CheckpointDamaged` when its checksum (or its zip's CRC) does not match, naming
    the first damaged key; ``notice(text)`` (default: a line on stderr, once per file) is told
    when a checkpoint has no checksum to verify (one written before eqhand stored one).
    """
    path = Path(path)
    if path.is_dir():
        for name in (BEST, LATEST):
            if (path / name).is_file():
                path = path / name
                break
        else:
            raise CheckpointError(f"no checkpoint in directory {path}: expected {BEST} or {LATEST} there "
                                  f"(written by `eqhand train --out {path}`)")
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}; pass the .pt file written by `eqhand train` "
                              f"(OUT/{LATEST} or OUT/{BEST})")
    ckpt = _torch_load(path, map_location)
    problem = checkpoint_problem(ckpt)
    if problem:
        _raise_if_crc_fails(path)
        raise CheckpointError(f"{path} is not a usable eqhand checkpoint: {problem}; use a checkpoint written by "
                              f"`eqhand train` (format {FORMAT_VERSION})")
    _verify(ckpt, path, notice)
    ckpt["path"] = str(path)
    return ckpt


def _torch_load(path: Path, map_location: str | torch.device) -> Any:
    try:
        with warnings.catch_warnings():  # torch's note on a file's pickle protocol is noise to a user
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError:
        # torch's own message advises re-running with weights_only=False, which would execute whatever
        # the file holds: never repeat that advice (nor any of torch's text here).
        if not zipfile.is_zipfile(path):
            raise CheckpointError(f"cannot load {path} as a checkpoint: it is not a torch file (or is damaged); "
                                  f"use a checkpoint written by `eqhand train` (OUT/{LATEST} or OUT/{BEST})") from None
        _raise_if_crc_fails(path)
        raise CheckpointError(
            f"refused {path}: it holds pickled Python objects (classes or code) besides tensors, which "
            f"eqhand never loads because loading them can run arbitrary code; use a checkpoint written by "
            f"`eqhand train`, or retrain") from None
    except Exception as exc:  # noqa: BLE001 - anything else torch.load raises means "not loadable"
        _raise_if_crc_fails(path)
        first = str(exc).splitlines()[0][:160] if str(exc) else ""
        raise CheckpointError(
            f"cannot load {path} as a checkpoint ({type(exc).__name__}: {first}): it is truncated or not a "
            f"torch file; use a checkpoint written by `eqhand train` (OUT/{LATEST} or OUT/{BEST})"
        ) from None


_DAMAGE_FIX = ("restore it from a copy, resume from the run's other checkpoint (best.pt / latest.pt) if that one is "
               "intact, or retrain")


def _raise_if_crc_fails(path: Path) -> None:
    """A :class:`CheckpointDamaged` naming the zip member whose CRC fails, when one does (a file that
    failed to load is told apart from one that was never a checkpoint)."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except Exception:  # noqa: BLE001 - not a readable zip: the caller's message stands
        return
    if bad is not None:
        raise CheckpointDamaged(f"{path} is damaged: its part {bad!r} fails the zip CRC check (bytes changed after it "
                                f"was written); {_DAMAGE_FIX}")


_NOTICED: set[str] = set()


def _verify(ckpt: dict[str, Any], path: Path, notice: Any) -> None:
    if DIGEST_KEY not in ckpt:
        if str(path) not in _NOTICED:
            _NOTICED.add(str(path))
            text = (f"note: {path} has no checksum (written by eqhand {ckpt.get('eqhand_version', '?')}, before "
                    f"checkpoints carried one), so damage to it cannot be detected; `eqhand train --resume` saves "
                    f"the next epoch with one")
            (notice or (lambda t: print(f"eqhand: {t}", file=sys.stderr)))(text)
        return
    problem = digest_problem(ckpt[DIGEST_KEY])
    bad = [problem] if problem else damaged_keys(ckpt, ckpt[DIGEST_KEY])
    if bad:
        what = problem or (f"key {bad[0]!r} does not match the checksum stored when it was saved"
                           + (f" ({len(bad)} keys differ)" if len(bad) > 1 else ""))
        raise CheckpointDamaged(f"{path} is damaged: {what}; {_DAMAGE_FIX}")


#: The keys every checkpoint holds and their types (``None`` allowed where listed).
_REQUIRED = {"format": int, "epoch": int, "global_step": int, "model_config": dict, "topology_hash": str,
             "train_config": dict, "metrics": dict, "best": dict, "extra": dict, "model": dict}
_OPTIONAL = {"optimizer": (dict, type(None)), "scheduler": (dict, type(None)), "rng": (dict, type(None)),
             "eqhand_version": str, DIGEST_KEY: dict}


def checkpoint_problem(ckpt: Any) -> str | None:
    """Why ``ckpt`` (what ``torch.load`` returned) is not an eqhand checkpoint, or ``None`` if it is."""
    if not isinstance(ckpt, dict):
        return f"it holds a {type(ckpt).__name__}, expected a dict"
    missing = [k for k in _REQUIRED if k not in ckpt]
    if "format" not in ckpt or "model" not in ckpt:
        return "no 'format'/'model' keys (a torch file, but not an eqhand checkpoint)"
    if ckpt["format"] != FORMAT_VERSION:
        return (f"checkpoint format {ckpt['format']!r}, this eqhand reads format {FORMAT_VERSION} (load it with "
                f"the eqhand version that wrote it)")
    if missing:
        return f"missing key(s) {missing}"
    for key, kind in {**_REQUIRED, **_OPTIONAL}.items():
        if key in ckpt and (not isinstance(ckpt[key], kind) or isinstance(ckpt[key], bool)):
            return f"key {key!r} is a {type(ckpt[key]).__name__}"
    if ckpt["epoch"] < 0 or ckpt["global_step"] < 0:
        return f"negative epoch {ckpt['epoch']} or global_step {ckpt['global_step']}"
    mc = ckpt["model_config"]
    if not isinstance(mc.get("name"), str) or not isinstance(mc.get("preset", ""), (str, type(None))) \
            or not isinstance(mc.get("overrides", {}), dict):
        return "model_config needs a 'name' (str), a 'preset' and an 'overrides' dict"
    size = ckpt["train_config"].get("image_size", 256)
    if not isinstance(size, int) or isinstance(size, bool) or size <= 0:
        return f"train_config.image_size is {size!r}, expected a positive integer"
    bad = [k for k, v in ckpt["model"].items() if not isinstance(k, str) or not isinstance(v, torch.Tensor)]
    if bad:
        return f"model state has {len(bad)} entries that are not named tensors (e.g. {bad[0]!r:.40})"
    return None


def describe_checkpoint(ckpt: Mapping[str, Any]) -> str:
    """One line naming the file, the model and the epoch a loaded checkpoint holds, and the best record."""
    name = ckpt.get("model_config", {}).get("name", "?")
    best = ckpt.get("best") or {}
    line = f"evaluating {ckpt.get('path', 'the checkpoint')}: {name}, epoch {ckpt.get('epoch')}"
    if best.get("epoch") is not None:
        what = "this epoch" if best["epoch"] == ckpt.get("epoch") else f"epoch {best['epoch']}"
        line += f" (best so far: {what}, {best.get('metric', 'metric')} {best.get('value', float('nan')):.4g})"
    return line


def _diff(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        name = f"{prefix}{k}"
        if k not in a:
            out.append(f"{name}: missing in the checkpoint, model has {b[k]!r}")
        elif k not in b:
            out.append(f"{name}: checkpoint has {a[k]!r}, missing in the model's config")
        elif isinstance(a[k], Mapping) and isinstance(b[k], Mapping):
            out.extend(_diff(a[k], b[k], name + "."))
        elif a[k] != b[k]:
            out.append(f"{name}: checkpoint has {a[k]!r}, model has {b[k]!r}")
    return out


def check_compatible(ckpt: Mapping[str, Any], *, model_config: Mapping[str, Any] | None = None,
                     topology_hash: str | None = None, model: torch.nn.Module | None = None) -> None:
    """Raise :class:`CheckpointMismatch` naming every field where ``ckpt`` differs from the model."""
    where = ckpt.get("path", "the checkpoint")
    if topology_hash is not None and ckpt.get("topology_hash") != topology_hash:
        raise CheckpointMismatch(
            f"{where} was trained on a mesh with topology hash {ckpt.get('topology_hash')!r}, the current "
            f"template has {topology_hash!r}: vertex order or faces differ, so its vertices would be "
            f"misread. Retrain on the current template (or load it with the template it was trained on)."
        )
    if model_config is not None:
        diffs = _diff(ckpt.get("model_config", {}), _jsonable(dict(model_config), "model_config"))
        if diffs:
            raise CheckpointMismatch(
                f"{where} was written for a different model configuration:\n  " + "\n  ".join(diffs)
                + "\nBuild the model from the checkpoint's model_config (eqhand.inference.model_from_checkpoint) "
                  "or train a new checkpoint for this configuration."
            )
    if model is not None:
        own = _unwrap(model).state_dict()
        saved = ckpt["model"]
        problems = [f"{k}: missing in the checkpoint" for k in own if k not in saved]
        problems += [f"{k}: not a parameter of the model" for k in saved if k not in own]
        problems += [f"{k}: checkpoint shape {tuple(saved[k].shape)}, model shape {tuple(own[k].shape)}"
                     for k in own if k in saved and tuple(saved[k].shape) != tuple(own[k].shape)]
        if problems:
            shown = problems[:8] + ([f"... and {len(problems) - 8} more"] if len(problems) > 8 else [])
            raise CheckpointMismatch(f"{where} does not fit the model's parameters:\n  " + "\n  ".join(shown))


def restore(ckpt: Mapping[str, Any], model: torch.nn.Module, optimizer: torch.optim.Optimizer | None = None,
            scheduler: Any | None = None, *, model_config: Mapping[str, Any] | None = None,
            topology_hash: str | None = None, restore_rng: bool = True) -> int:
    """Load model (and optimiser, scheduler, RNG) states from ``ckpt``; return the completed epochs.

    Checks :func:`check_compatible` first, so a mismatched model is refused before anything changes.
    """
    check_compatible(ckpt, model_config=model_config, topology_hash=topology_hash, model=model)
    _unwrap(model).load_state_dict(ckpt["model"])
    if optimizer is not None:
        if ckpt.get("optimizer") is None:
            raise CheckpointError(f"{ckpt.get('path', 'checkpoint')} holds no optimiser state; it cannot resume training")
        optimizer.load_state_dict(ckpt["optimizer"])
    if scheduler is not None and ckpt.get("scheduler") is not None:
        scheduler.load_state_dict(ckpt["scheduler"])
    if restore_rng and ckpt.get("rng") is not None:
        set_rng_state(ckpt["rng"])
    return int(ckpt["epoch"])


def resume_checkpoint(folder: str | os.PathLike, map_location: str | torch.device = "cpu", *,
                      notice: Any = None, repair: bool = False) -> dict[str, Any] | None:
    """The checkpoint ``eqhand train --resume`` continues from: ``folder/latest.pt``, or ``None`` when
    there is none.

    When ``latest.pt`` is damaged or unreadable (a :class:`CheckpointError` other than a mismatch),
    ``best.pt`` is taken instead only if it verifies (it carries a checksum and that matches), and
    ``notice`` (default: stderr) says so; otherwise the error names both files. ``repair``: then
    also replace the damaged ``latest.pt`` by a copy of ``best.pt`` (atomically), so that a run with
    nothing left to train is consistent too.
    """
    folder = Path(folder)
    latest, best = folder / LATEST, folder / BEST
    if not latest.exists():
        return None
    say = notice or (lambda t: print(f"eqhand train: {t}", file=sys.stderr))
    try:
        return load_checkpoint(latest, map_location, notice=notice)
    except CheckpointMismatch:
        raise
    except CheckpointError as exc:
        reason = str(exc)
        if not best.is_file():
            raise CheckpointError(f"cannot resume from {latest}: {reason} (and there is no {BEST} to fall back to)") from None
    try:
        ck = load_checkpoint(best, map_location, notice=lambda _: None)
        if DIGEST_KEY not in ck:
            raise CheckpointError(f"{best} has no checksum, so it cannot be verified")
    except CheckpointError as exc2:
        raise CheckpointError(f"cannot resume from {latest}: {reason}; nor from {best}: {exc2}") from None
    if repair:
        atomic_write_bytes(latest, best.read_bytes(), fsync=True)
    first = reason.split(";")[0]
    why = first.removeprefix(f"{latest} ") if first.startswith(f"{latest} ") else f"cannot be used ({first})"
    say(f"{latest} {why}; resuming from {best} (epoch {ck['epoch']}), "
        f"which verifies" + (f"; {LATEST} is replaced by a copy of it" if repair else "")
        + "; the epochs after it are trained again")
    return ck
