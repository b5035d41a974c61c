"""Compile time of ``J`` and ``J + dJ`` of the simplified model's propagation, by its parts.

Compiling one ``J + dJ`` program takes seconds on this machine. This script
lowers and compiles
:func:`~simpilco.engine.evaluate_policy` of a system's residual model
without the GP (the refinement's and the continuation's objective) with the
system's RBF policy, for four one-step models ``f``: the system's own
simplified step, its RK4 integration with 1 and with 10 sub-steps, and a
linear stand-in ``x + 0.05 [x_2.., u]`` with no physics at all. Printed per
model and program: the seconds of lowering (JAX) and of compiling (XLA),
and the instructions of the optimised HLO. The difference between a model
and the linear stand-in is what its physics costs to compile.

.. code-block:: bash

    SIMPILCO_JAX_CACHE=off python perf/compile_parts.py --system cartpole-band/k25 --centres 100
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np
from _output import print_results

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy, evaluate_policy
from simpilco.learners.refinement import simplified_propagation
from simpilco.systems import get_system


@dataclass(frozen=True)
class _Linear:
    """``x + 0.05 [x_2.., u]``: a one-step model with no physics."""

    state_dim: int

    def __call__(self, x, u):
        return x + 0.05 * jnp.concatenate([x[1:], jnp.reshape(u, (-1,))])[: self.state_dim]


def compile_parts(name: str, centres: int) -> dict:
    """The module docstring's figures for system ``name``."""
    system = get_system(name)
    policy = RBFPolicy.for_system(system, centres)
    params = policy.init_params(0, np.asarray(system.init_mean), np.asarray(system.init_cov))
    base = simplified_propagation(system)
    models = {
        "simplified_step": system.simplified_step,
        "rk4_1_substep": dataclasses.replace(system.model, substeps=1).step,
        "rk4_10_substeps": dataclasses.replace(system.model, substeps=10).step,
        "linear": _Linear(system.state_dim),
    }
    out = {}
    for label, step in models.items():
        dynamics = dataclasses.replace(base.dynamics, simplified=step)
        for gradient in (False, True):
            clock = time.perf_counter()
            lowered = evaluate_policy.lower(
                policy, params, dynamics, base.cost, base.init, gradient=gradient
            )
            lower_s = time.perf_counter() - clock
            clock = time.perf_counter()
            compiled = lowered.compile()
            compile_s = time.perf_counter() - clock
            instructions = sum(" = " in line for line in compiled.as_text().splitlines())
            out[f"{label}/{'J+dJ' if gradient else 'J'}"] = {
                "lower_s": round(lower_s, 2),
                "compile_s": round(compile_s, 2),
                "hlo_instructions": instructions,
            }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="cartpole-band/k25")
    parser.add_argument("--centres", type=int, default=100, help="RBF centres of the policy")
    args = parser.parse_args()
    print_results(
        {"benchmark": "compile parts", args.system: compile_parts(args.system, args.centres)}
    )


if __name__ == "__main__":
    main()
