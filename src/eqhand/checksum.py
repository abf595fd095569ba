"""A checkpoint's own checksum: a SHA-256 of every leaf, stored when saving, verified when loading.

A checkpoint (:mod:`eqhand.checkpoint`) is a tree of dicts and lists whose leaves are tensors and
JSON-able values. Its *leaves* are named by their dotted paths: every tensor
(``model.decoder.net.2.weight``, ``optimizer.state.3.exp_avg``, ``rng.torch``) and every subtree
that holds no tensor, as one value (``train_config``, ``best``, ``optimizer.param_groups``).
:func:`digest_of` gives ``{"format": DIGEST_FORMAT, "leaves": {path: sha256 hex}}``, where a
tensor's hash covers its dtype, shape and bytes and any other leaf's its canonical JSON (or its
``repr`` where it is not JSON-able).

Identity: ``damaged_keys(ckpt, digest_of(ckpt)) == []`` for any checkpoint, and a change to any
byte of any tensor, or to any value, makes the path of that leaf the first entry of
:func:`damaged_keys` (in the order the leaves were saved). A leaf added or removed counts too, and
a damaged record of the checksum itself names the leaf whose hash no longer matches.

What it costs (``benchmarks/``, docs/PERFORMANCE.md): one pass of SHA-256 over the tensor bytes
per save and per load.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator, Mapping
from typing import Any

import torch

__all__ = ["DIGEST_KEY", "DIGEST_FORMAT", "leaves", "digest_of", "damaged_keys", "digest_problem"]

#: The checkpoint key holding the checksum record.
DIGEST_KEY = "digest"
#: The record's format: one SHA-256 per leaf.
DIGEST_FORMAT = "sha256-per-leaf/1"


def _holds_tensor(obj: Any) -> bool:
    if isinstance(obj, torch.Tensor):
        return True
    if isinstance(obj, Mapping):
        return any(_holds_tensor(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(_holds_tensor(v) for v in obj)
    return False


def leaves(tree: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``(dotted path, leaf)`` of ``tree`` in its own order (see the module docstring); the top-level
    :data:`DIGEST_KEY` is left out."""
    if isinstance(tree, Mapping) and _holds_tensor(tree):
        for k, v in tree.items():
            if not prefix and k == DIGEST_KEY:
                continue
            yield from leaves(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(tree, (list, tuple)) and _holds_tensor(tree):
        for i, v in enumerate(tree):
            yield from leaves(v, f"{prefix}.{i}" if prefix else str(i))
    else:
        yield prefix, tree


def _leaf_hash(value: Any) -> str:
    h = hashlib.sha256()
    if isinstance(value, torch.Tensor):
        t = value.detach()
        h.update(f"tensor|{t.dtype}|{tuple(t.shape)}|".encode())
        flat = t.cpu().contiguous().reshape(-1)
        if flat.numel():
            h.update(flat.view(torch.uint8).numpy().data)
    else:
        try:
            text = json.dumps(value, sort_keys=True, allow_nan=True)
        except (TypeError, ValueError):
            text = repr(value)
        h.update(b"value|" + text.encode("utf-8", "surrogatepass"))
    return h.hexdigest()


def digest_of(ckpt: Mapping[str, Any]) -> dict[str, Any]:
    """The checksum record of ``ckpt`` (every leaf but the record itself)."""
    return {"format": DIGEST_FORMAT, "leaves": {path: _leaf_hash(v) for path, v in leaves(ckpt)}}


def digest_problem(record: Any) -> str | None:
    """Why ``record`` is not a checksum record of :data:`DIGEST_FORMAT`, or ``None``."""
    if not isinstance(record, Mapping) or record.get("format") != DIGEST_FORMAT:
        got = record.get("format") if isinstance(record, Mapping) else type(record).__name__
        return f"its checksum record has format {got!r}, expected {DIGEST_FORMAT!r}"
    stored = record.get("leaves")
    if not isinstance(stored, Mapping) or not all(isinstance(k, str) and isinstance(v, str) and len(v) == 64
                                                  for k, v in stored.items()):
        return "its checksum record is damaged (expected a SHA-256 per key)"
    return None


def damaged_keys(ckpt: Mapping[str, Any], record: Mapping[str, Any]) -> list[str]:
    """The leaves of ``ckpt`` whose hash differs from ``record`` (missing or extra ones included),
    in the order they were saved; ``[]`` when the checkpoint is intact."""
    now = dict(leaves(ckpt))
    stored = record["leaves"]
    bad = [p for p, want in stored.items() if p not in now or _leaf_hash(now[p]) != want]
    return bad + [p for p in now if p not in stored]
