"""The persistent compilation cache: bounded, and safe to share between processes."""

import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

_COUNT_HITS = """
import jax, jax.numpy as jnp
hits = []
jax.monitoring.register_event_listener(
    lambda name, **_: hits.append(name) if name.endswith("/cache_hits") else None)
"""


def _run(folder: Path, setup: str, program: str) -> subprocess.CompletedProcess:
    """A Python process with the cache in ``folder``: ``setup``, then jit ``program`` of 1.0."""
    script = (
        textwrap.dedent(_COUNT_HITS)
        + textwrap.dedent(setup)
        + textwrap.dedent(
            f"""
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
        print(float(jax.jit({program})(1.0)), len(hits))
        """
        )
    )
    env = {"SIMPILCO_JAX_CACHE": str(folder), "JAX_PLATFORMS": "cpu", "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )


_SIMPILCO = """
from simpilco.learners.cache import enable_compilation_cache
enable_compilation_cache()
"""


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith("-cache"))


def test_a_cached_program_is_written_under_the_file_lock_and_read_back(tmp_path):
    """JAX takes its file lock only for a bounded cache; a second process finds the entry."""
    outputs = [_run(tmp_path, _SIMPILCO, "lambda x: jnp.sin(x) * 3.0") for _ in range(2)]
    assert (tmp_path / ".lockfile").exists()
    assert len(_entries(tmp_path)) == 1, sorted(p.name for p in tmp_path.iterdir())
    (value, hits_first), (again, hits_second) = (o.stdout.split() for o in outputs)
    assert value == again and (hits_first, hits_second) == ("0", "1")
    assert "Error" not in outputs[1].stderr


def test_a_folder_an_unbounded_cache_wrote_is_read_and_written_to(tmp_path):
    """Entries of an unbounded cache (simpilco up to 0.9.11) have no last-use file, and a
    bounded cache failed every write beside them."""
    unbounded = f'jax.config.update("jax_compilation_cache_dir", {str(tmp_path)!r})'
    _run(tmp_path, unbounded, "lambda x: jnp.cos(x) * 2.0")
    old = _entries(tmp_path)
    assert len(old) == 1 and not (tmp_path / ".lockfile").exists()
    new = _run(tmp_path, _SIMPILCO, "lambda x: jnp.tanh(x) * 5.0")
    again = _run(tmp_path, _SIMPILCO, "lambda x: jnp.cos(x) * 2.0")
    assert "Error" not in new.stderr + again.stderr, new.stderr + again.stderr
    assert len(_entries(tmp_path)) == 2 and set(old) < set(_entries(tmp_path))
    assert again.stdout.split()[1] == "1"  # the old entry read back


def test_the_lock_the_bounded_cache_needs_is_installed_with_simpilco():
    """Without ``filelock`` JAX reads no entry of a bounded cache (a warning per program)."""
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    declared = tomllib.loads(pyproject.read_text())["project"]["dependencies"]
    assert "filelock" in {re.split(r"[<>=\[ ;]", d, maxsplit=1)[0] for d in declared}
