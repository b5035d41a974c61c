"""simpilco: data-efficient reinforcement learning with a simplified physics model.

Importing the package switches JAX to float64: every GP and propagation
computation in simpilco runs in double precision.
"""

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

__all__ = ["__version__"]
