"""What every timing script prints: its results as JSON, with the machine and JAX version."""

from __future__ import annotations

import json
import platform

import jax


def print_results(results: dict) -> None:
    """Print ``results`` plus ``machine`` and ``jax`` as indented JSON on stdout."""
    machine = (
        f"{platform.processor() or platform.machine()}, {jax.device_count()} "
        f"{jax.default_backend()} device(s)"
    )
    print(json.dumps({**results, "machine": machine, "jax": jax.__version__}, indent=1))
