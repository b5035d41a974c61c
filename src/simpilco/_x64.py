"""JAX in float64: every GP and propagation computation in simpilco runs in double precision.

Each simpilco package that computes with JAX (:mod:`simpilco.engine`,
:mod:`simpilco.systems`, :mod:`simpilco.learners`' numerical modules through
them, :mod:`simpilco.export`) imports this module first; the package root
does not, so that ``simpilco --help`` starts without loading JAX.
"""

import jax

jax.config.update("jax_enable_x64", True)
