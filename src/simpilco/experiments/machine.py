"""The machine and software a suite ran on (recorded in ``benchmark.json``)."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["cpu_description", "machine_info", "source_commit"]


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


_VECTOR_SETS = (
    ("avx512f", "AVX-512"),
    ("avx2", "AVX2"),
    ("avx", "AVX"),
    ("sve", "SVE"),
    ("neon", "NEON"),
    ("asimd", "ASIMD"),
)
"""The ``/proc/cpuinfo`` flag of each vector instruction set, widest first, and its name
(64-bit ARM kernels list NEON as ``asimd``, 32-bit ones as ``neon``)."""


def cpu_description(cpuinfo: str, fallback: str) -> str:
    """The first processor of ``/proc/cpuinfo``'s text: its model name, family and model
    numbers and its widest vector instruction set (``"AMD EPYC (family 26, model 2,
    AVX-512)"``); ``fallback`` for the name where the text has none.

    XLA compiles for the CPU it runs on, so a run need not repeat to the last digit on
    another CPU: two machines both named ``AMD EPYC`` gave other costs to the same seed.
    """
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        key, colon, value = line.partition(":")
        if not line.strip() and fields:
            break  # the first processor's block ends at its blank line
        if colon:
            fields.setdefault(key.strip(), value.strip())
    flags = (fields.get("flags") or fields.get("Features") or "").split()
    detail = [f"family {fields['cpu family']}"] if "cpu family" in fields else []
    detail += [f"model {fields['model']}"] if "model" in fields else []
    detail += [name for flag, name in _VECTOR_SETS if flag in flags][:1]
    name = fields.get("model name", fallback)
    return f"{name} ({', '.join(detail)})" if detail else name


def machine_info() -> dict[str, Any]:
    """The machine and software the runs ran on, simpilco's version and commit included."""
    import cma
    import jax
    import jaxlib
    import numpy
    import scipy

    import simpilco

    fallback = platform.processor() or platform.machine()
    try:
        cpu = cpu_description(Path("/proc/cpuinfo").read_text(), fallback)
    except OSError:
        cpu = fallback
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
        "scipy": scipy.__version__,
        "cma": cma.__version__,
        "jax_backend": jax.default_backend(),
        "jax_devices": f"{len(devices)} x {devices[0].device_kind}",
        "jax_compilation_cache": cache,
    }
