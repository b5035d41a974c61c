"""simpilco: data-efficient reinforcement learning with a simplified physics model.

Importing any of simpilco's numerical packages (:mod:`simpilco.engine`,
:mod:`simpilco.systems`, :mod:`simpilco.learners`) switches JAX to float64;
the package root itself loads no JAX.
"""

__version__ = "0.9.22"

__all__ = ["__version__"]
