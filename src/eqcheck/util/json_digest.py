"""A JSON document that carries its own checksum: the SHA-256 of its canonical text, stored in it.

``with_digest(doc)`` adds ``"sha256"``: the hex SHA-256 of ``doc`` (without that key) dumped with
sorted keys and no whitespace. ``digest_problem(doc)`` recomputes it after reading: ``None`` when it
matches or the document has none (written before documents carried one), else one line saying the
document changed after it was written. A changed number, a changed name, a key added or removed:
each changes the canonical text (JSON numbers and strings round-trip exactly through ``json``).

Identity: ``digest_problem(json.loads(json.dumps(with_digest(d)))) is None`` for any JSON-able ``d``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["DIGEST_KEY", "canonical_digest", "with_digest", "digest_problem"]

DIGEST_KEY = "sha256"


def canonical_digest(doc: Mapping[str, Any]) -> str:
    """The SHA-256 of ``doc`` without :data:`DIGEST_KEY`, as canonical JSON."""
    body = {k: v for k, v in doc.items() if k != DIGEST_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def with_digest(doc: Mapping[str, Any]) -> dict[str, Any]:
    """``doc`` with its checksum under :data:`DIGEST_KEY` (a new dict)."""
    return {**{k: v for k, v in doc.items() if k != DIGEST_KEY}, DIGEST_KEY: canonical_digest(doc)}


def digest_problem(doc: Any) -> str | None:
    """Why ``doc`` does not match the checksum it carries, or ``None`` (it matches, or carries none)."""
    if not isinstance(doc, Mapping) or DIGEST_KEY not in doc:
        return None
    if doc[DIGEST_KEY] != canonical_digest(doc):
        return ("its content does not match the SHA-256 it carries (\"sha256\"): it changed after it was written "
                "(a damaged or edited file)")
    return None
