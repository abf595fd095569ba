"""Files of the synthetic datasets, byte for byte deterministic and written atomically.

``atomic_write_bytes(path, data)`` leaves either the old file or the new one under ``path``, never
part of one (a temporary file in the same folder, then ``os.replace``); PNG and NPZ bytes depend
only on the arrays (no metadata, fixed zip timestamps); :class:`ManifestWriter` streams a JSON
manifest whose bytes equal ``atomic_write_json`` of the whole manifest.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from eqcheck.util import atomic
from eqcheck.util.full_disk import storage_error

__all__ = ["atomic_write_bytes", "atomic_write_json", "png_bytes", "npz_bytes", "sha256", "file_sha256",
           "ManifestWriter"]

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, durable: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (:func:`eqcheck.util.atomic.atomic_write_bytes`).

    ``durable`` also fsyncs the file before the rename (used for the manifests). Samples skip it:
    an interrupted process cannot leave a partial file under the final name either way, and after
    a power loss the hash checks on resume catch a sample whose content did not reach the disk.
    """
    atomic.atomic_write_bytes(path, data, fsync=durable)


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode(), durable=True)


def png_bytes(image: np.ndarray) -> bytes:
    """PNG bytes of an ``(H, W, 3)`` uint8 image (deterministic: no metadata; fast zlib level 1)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image), mode="RGB").save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def npz_bytes(arrays: dict) -> bytes:
    """NPZ bytes with fixed zip timestamps (``numpy.savez_compressed`` stamps the current time)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            arr_buf = io.BytesIO()
            np.lib.format.write_array(arr_buf, np.asanyarray(arrays[key]), allow_pickle=False)
            zf.writestr(info, arr_buf.getvalue(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)
    return buf.getvalue()


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    return sha256(Path(path).read_bytes())



class ManifestWriter:
    """Writes one split manifest entry by entry (byte-identical to ``atomic_write_json`` of the whole
    manifest): entries arrive in stem order, so memory does not grow with the split's size."""

    def __init__(self, path: Path, header: dict) -> None:
        self.path, self.n = path, 0
        text = json.dumps({**header, "samples": ["\0"]}, indent=2, sort_keys=True) + "\n"
        self.head, self.tail = text.split('"\\u0000"')
        self.empty = json.dumps({**header, "samples": []}, indent=2, sort_keys=True) + "\n"
        self._target = atomic.atomic_open(path, "w", encoding="utf-8", fsync=True)
        self.fh = self._target.__enter__()
        self.size = 0  # bytes written so far (a full disk's message says how many the manifest needs)
        self._write(self.head)

    def _write(self, text: str, final: bool = False) -> None:
        size = len(text.encode("utf-8"))
        try:
            self.fh.write(text)
            if final:
                self._target.__exit__(None, None, None)
        except OSError as exc:  # a full disk while streaming: one line naming the manifest and its size
            full = storage_error(exc.__cause__ or exc, self.path, **({"needed": self.size + size} if final else
                                                                      {"written": self.size + size}))
            if full is None:
                raise
            raise full from exc
        self.size += size

    def add(self, entry: dict) -> None:
        self._write((",\n    " if self.n else "") + json.dumps(entry, indent=2, sort_keys=True).replace("\n", "\n    "))
        self.n += 1

    def close(self, keep: bool) -> None:
        """Move the manifest into place (``keep``), or drop it: an incomplete split has no manifest."""
        if not keep:
            self._target.__exit__(RuntimeError, RuntimeError("incomplete split"), None)  # removes the temporary
            return
        if self.n == 0:
            self.fh.seek(0)
            self.fh.truncate()
            self.size = 0
            self._write(self.empty, final=True)
        else:
            self._write(self.tail, final=True)
