"""JAX's persistent compilation cache for learning runs.

Compiling the gradient of the expected return takes seconds; the cache
keeps compiled programs on disk so that a second run (a resumed run, the
next seed of a benchmark) of the same shapes loads them instead. Set
``SIMPILCO_JAX_CACHE`` to choose the folder, or to ``off`` to disable it.

The folder is bounded (:data:`MAX_CACHE_BYTES`, least recently used entries
go first). The bound also makes JAX read and write every entry under a file
lock: without one, JAX writes an entry in place, so a second process sharing
the folder (a benchmark's workers, the test suite's workers) could read an
entry half written. The lock is the ``filelock`` package's (a dependency:
without it JAX reads no entry of a bounded cache). An entry JAX cannot read
(unreadable, or its lock not taken within 10 s) is compiled again, with a
warning.

A bounded cache keeps each entry's last use in a file beside it
(``<key>-atime`` beside ``<key>-cache``) and fails every write while an entry
lacks one, as every entry an unbounded cache wrote does (simpilco up to
0.9.11). :func:`enable_compilation_cache` gives such entries the time they
were written, so a folder from an earlier version stays in use.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = ["enable_compilation_cache"]

MAX_CACHE_BYTES = 4 * 2**30
"""Disk the cache may take, 4 GiB (a whole 20-seed suite's programs take tens of MB)."""

_ENTRY, _LAST_USE = "-cache", "-atime"
"""Suffixes of an entry and of its last-use file in JAX's cache folder (``jax._src.lru_cache``)."""

_enabled = False


def enable_compilation_cache() -> Path | None:
    """Turn the cache on (once per process); returns its folder, or ``None`` if disabled."""
    global _enabled
    setting = os.environ.get("SIMPILCO_JAX_CACHE", "")
    if setting.lower() == "off":
        return None
    folder = Path(setting) if setting else Path.home() / ".cache" / "simpilco" / "jax"
    if not _enabled:
        folder.mkdir(parents=True, exist_ok=True)
        _date_unbounded_entries(folder)
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_compilation_cache_max_size", MAX_CACHE_BYTES)
        _enabled = True
    return folder


def _date_unbounded_entries(folder: Path) -> None:
    """Give each entry without a last-use file one: its write time, in JAX's format."""
    for entry in folder.glob("*" + _ENTRY):
        last_use = entry.with_name(entry.name.removesuffix(_ENTRY) + _LAST_USE)
        try:
            if not last_use.exists():
                last_use.write_bytes(entry.stat().st_mtime_ns.to_bytes(8, "little"))
        except OSError:  # evicted meanwhile by another process sharing the folder
            continue
