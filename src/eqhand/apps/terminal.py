"""Output to the terminal never stops the work: text a stream cannot encode falls back to ASCII.

With ``PYTHONIOENCODING=ascii`` (or a C locale), printing ``°`` raises ``UnicodeEncodeError``
after all the work, and what was to be written after it is lost. :func:`ascii_fallback` gives the
standard streams the ``"eqhand-ascii"`` error handler instead: each character the encoding lacks
becomes its ASCII spelling (``°`` -> `` deg``, ``²`` -> ``^2``, ``—`` -> ``-``, accented letters
without their accents), or ``?``. Streams that already have a lenient handler are left alone.

Identity: ``s.encode("ascii", "eqhand-ascii")`` never raises, and equals ``s.encode("ascii")``
for an ASCII ``s``.

>>> "45°, 3 mm²".encode("ascii", "eqhand-ascii")
b'45 deg, 3 mm^2'
"""

from __future__ import annotations

import codecs
import sys
import unicodedata
from typing import Any

__all__ = ["ERRORS", "ascii_fallback", "to_ascii"]

ERRORS = "eqhand-ascii"

_SPELLINGS = {"°": " deg", "²": "^2", "³": "^3", "—": "-", "–": "-", "−": "-", "×": "x", "·": ".", "…": "...",
              "→": "->", "←": "<-", "≤": "<=", "≥": ">=", "±": "+-", "µ": "u", "μ": "u", "‘": "'", "’": "'",
              "“": '"', "”": '"', "≈": "~", "√": "sqrt", "∞": "inf", "λ": "lambda", "θ": "theta", "π": "pi"}


def _spell(ch: str) -> str:
    if ch in _SPELLINGS:
        return _SPELLINGS[ch]
    plain = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
    return plain or "?"


def to_ascii(error: UnicodeError) -> tuple[str, int]:
    """The codec error handler: the ASCII spelling of the characters that failed."""
    if not isinstance(error, UnicodeEncodeError):
        raise error
    return "".join(_spell(c) for c in error.object[error.start:error.end]), error.end


codecs.register_error(ERRORS, to_ascii)


def ascii_fallback(*streams: Any) -> None:
    """Give ``streams`` (default ``sys.stdout`` and ``sys.stderr``) the ASCII fallback where their
    error handler is ``strict``; streams that cannot be reconfigured are left as they are."""
    for stream in streams or (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors=ERRORS)
            except (ValueError, OSError):  # a closed or detached stream
                pass
