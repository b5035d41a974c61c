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
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = ["enable_compilation_cache"]

MAX_CACHE_BYTES = 4 * 2**30
"""Disk the cache may take, 4 GiB (a whole 20-seed suite's programs take tens of MB)."""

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
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_compilation_cache_max_size", MAX_CACHE_BYTES)
        _enabled = True
    return folder
