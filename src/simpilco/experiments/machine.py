"""The machine and software a suite ran on (recorded in ``benchmark.json``)."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["machine_info", "source_commit"]


def source_commit() -> str | None:
    """The git commit of the simpilco source that runs (``+`` appended when its tracked
    files differ from it), or ``None`` when it is not a git checkout (an installed wheel)."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(here), *args], capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "--short=12", "HEAD")
    if not commit:
        return None
    changed = git("status", "--porcelain", "--untracked-files=no", "--", str(here.parent))
    return commit + ("+" if changed else "")


def machine_info() -> dict[str, Any]:
    """The machine and software the runs ran on, simpilco's version and commit included."""
    import jax
    import jaxlib
    import numpy

    import simpilco

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cache = os.environ.get("SIMPILCO_JAX_CACHE", "") or "~/.cache/simpilco/jax"
    devices = jax.devices()
    return {
        "simpilco": simpilco.__version__,
        "commit": source_commit(),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": numpy.__version__,
        "jax_backend": jax.default_backend(),
        "jax_devices": f"{len(devices)} x {devices[0].device_kind}",
        "jax_compilation_cache": cache,
    }
