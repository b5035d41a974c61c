"""Shared pytest configuration.

Importing :mod:`simpilco` here switches JAX to float64 before any test
module touches jax, whatever the collection order.
"""

import simpilco  # noqa: F401
