"""Shared pytest configuration.

Importing :mod:`simpilco.engine` here switches JAX to float64 before any
test module touches jax, whatever the collection order.

The tests run with JAX's persistent compilation cache off
(``SIMPILCO_JAX_CACHE=off``, inherited by the worker processes they start),
and each module's compiled programs are freed when it ends. On 2026-12-13 the
cold-cache suite crashed inside XLA at the same test three times (abort in
the cache's read, abort in its write, then a segmentation fault in the
compiler with the cache off); with both measures it passed (408 tests). The
likeliest cause, not proven, is the number of programs kept in one process
(vm.max_map_count is 65530 here).
"""

import os

import jax
import pytest

import simpilco.engine  # noqa: F401


@pytest.fixture(autouse=True, scope="session")
def _no_compilation_cache():
    previous = os.environ.get("SIMPILCO_JAX_CACHE")
    os.environ["SIMPILCO_JAX_CACHE"] = "off"
    yield
    if previous is None:
        os.environ.pop("SIMPILCO_JAX_CACHE")
    else:
        os.environ["SIMPILCO_JAX_CACHE"] = previous


@pytest.fixture(autouse=True, scope="module")
def _fresh_jax_caches():
    """Free the programs each test module compiled once it is done.

    The whole suite runs in one process; with every program kept the XLA
    compiler crashed (segmentation fault, abort) late in the suite. Then the
    residual learner still compiled anew for each fitted force; since commit
    815e3b3 (2026-12-13) the force is traced data, but the measure stays.
    """
    yield
    jax.clear_caches()
