"""Crash-safe file writes and tolerant reads for the run directory.

Every file is written to a temporary name, flushed to disk and renamed, so a
crash or ``SIGKILL`` leaves either the old file or the new one, never a torn
one. A JSON-lines file is appended and synced line by line; a torn last line
(a crash while appending) is dropped when it is read back.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_write", "npz_bytes", "read_json", "read_json_lines", "to_json"]


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a synced temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def npz_bytes(arrays: dict[str, Any]) -> bytes:
    """The bytes of an (uncompressed) ``.npz`` archive of named arrays."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(obj: Any, indent: int | None = 2) -> str:
    """JSON text of plain data, NumPy arrays and scalars included (NaN and inf kept)."""
    return json.dumps(obj, indent=indent, default=_json_default, allow_nan=True)


def read_json(path: Path) -> Any:
    """The JSON document in ``path``; ``None`` if it is absent or not JSON."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def read_json_lines(path: Path) -> list[Any]:
    """The JSON lines of ``path`` up to the first that does not parse (a torn last
    line); ``[]`` if the file is absent."""
    try:
        text = path.read_text()
    except OSError:
        return []
    lines = []
    for raw in text.splitlines():
        try:
            lines.append(json.loads(raw))
        except json.JSONDecodeError:
            break
    return lines
