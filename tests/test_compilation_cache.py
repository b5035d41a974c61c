"""The persistent compilation cache: bounded, and safe to share between processes."""

import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path


def test_a_cached_program_is_written_under_the_file_lock_and_read_back(tmp_path):
    """JAX takes its file lock only for a bounded cache; a second process finds the entry."""
    script = textwrap.dedent(
        """
        import jax, jax.numpy as jnp
        from simpilco.learners.cache import enable_compilation_cache
        enable_compilation_cache()
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
        hits = []
        jax.monitoring.register_event_listener(
            lambda name, **_: hits.append(name) if name.endswith("/cache_hits") else None)
        print(float(jax.jit(lambda x: jnp.sin(x) * 3.0)(1.0)), len(hits))
        """
    )
    env = {"SIMPILCO_JAX_CACHE": str(tmp_path), "JAX_PLATFORMS": "cpu", "PATH": "/usr/bin:/bin"}
    outputs = [
        subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        for _ in range(2)
    ]
    assert (tmp_path / ".lockfile").exists()
    entries = [p for p in tmp_path.iterdir() if p.name.endswith("-cache")]
    assert len(entries) == 1, sorted(p.name for p in tmp_path.iterdir())
    (value, hits_first), (again, hits_second) = (o.stdout.split() for o in outputs)
    assert value == again and (hits_first, hits_second) == ("0", "1")
    assert "Error" not in outputs[1].stderr


def test_the_lock_the_bounded_cache_needs_is_installed_with_simpilco():
    """Without ``filelock`` JAX reads no entry of a bounded cache (a warning per program)."""
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    declared = tomllib.loads(pyproject.read_text())["project"]["dependencies"]
    assert "filelock" in {re.split(r"[<>=\[ ;]", d, maxsplit=1)[0] for d in declared}
