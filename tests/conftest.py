"""Shared pytest configuration.

Importing :mod:`simpilco.engine` here switches JAX to float64 before any
test module touches jax, whatever the collection order.

JAX's persistent compilation cache gets one folder for the whole session,
new each time and shared by the xdist workers (``SIMPILCO_JAX_CACHE``,
inherited by the child processes the tests start): a program that one test
module, a worker, a command-line run in a child process or a Ray worker
compiled is read back when another compiles it again, and nothing outside
the session is read, so every run of the suite starts cold. The cache locks
each entry it reads or writes (:mod:`simpilco.learners.cache`), so the
workers never read one half written. The user's cache
(``~/.cache/simpilco``) is never touched.

Each module's compiled programs are freed when it ends. On 2026-12-13 the
suite, then run in one process, crashed inside XLA at the same test three
times (abort in the cache's read, abort in its write, then a segmentation
fault in the compiler with the cache off), and passed with the programs
freed per module; the likeliest cause, not proven, is the number of
programs kept in one process (vm.max_map_count is 65530 here).
"""

import os

import jax
import pytest

import simpilco.engine  # noqa: F401
from simpilco.learners.cache import enable_compilation_cache


@pytest.fixture(autouse=True, scope="session")
def _session_compilation_cache(tmp_path_factory, worker_id):
    # each xdist worker has its own base folder under the session's; the cache sits beside them
    session_root = tmp_path_factory.getbasetemp()
    if worker_id != "master":
        session_root = session_root.parent
    folder = session_root / "jax-cache"
    folder.mkdir(exist_ok=True)
    previous = os.environ.get("SIMPILCO_JAX_CACHE")
    os.environ["SIMPILCO_JAX_CACHE"] = str(folder)
    enable_compilation_cache()
    yield
    if previous is None:
        os.environ.pop("SIMPILCO_JAX_CACHE")
    else:
        os.environ["SIMPILCO_JAX_CACHE"] = previous


@pytest.fixture(autouse=True, scope="module")
def _fresh_jax_caches():
    """Free the programs each test module compiled once it is done.

    With every program kept in one process the XLA compiler crashed
    (segmentation fault, abort) late in the suite. Then the residual learner
    still compiled anew for each fitted force; since commit 815e3b3
    (2026-12-13) the force is traced data, but the measure stays.
    """
    yield
    jax.clear_caches()
