"""Shared pytest configuration.

Importing :mod:`simpilco` here switches JAX to float64 before any test
module touches jax, whatever the collection order.

The tests keep JAX's persistent compilation cache in a folder of their own
(shared with the worker processes they start), not the user's
``~/.cache/simpilco/jax``: a benchmark writing there while a test read an
entry aborted the test process (session 6).
"""

import os

import pytest

import simpilco  # noqa: F401


@pytest.fixture(autouse=True, scope="session")
def _own_compilation_cache(tmp_path_factory):
    previous = os.environ.get("SIMPILCO_JAX_CACHE")
    os.environ["SIMPILCO_JAX_CACHE"] = str(tmp_path_factory.mktemp("jax-cache"))
    yield
    if previous is None:
        os.environ.pop("SIMPILCO_JAX_CACHE")
    else:
        os.environ["SIMPILCO_JAX_CACHE"] = previous
