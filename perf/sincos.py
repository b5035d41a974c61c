"""``simpilco.sincos`` against XLA's float64 ``sin`` and ``cos``, alone and in a CMA-ES population.

Prints one JSON object: the nanoseconds per element of ``jnp.sin`` and
``jnp.cos`` together and of :func:`~simpilco.sincos.sincos`, on ``--elements``
float64 values in a compiled loop; and the median milliseconds of scoring one
CMA-ES population of ``residual`` on ``--system`` (40 candidates about its
initial policy, or with ``--around`` about the first candidate of a learned
iteration's policy file, 16 starts, the simplified model) with the system's derivative
as it is and with its ``sincos`` replaced by ``jnp.sin`` and ``jnp.cos``. Both
scoring programs are compiled ahead of time in one process (JAX's caches
cleared between them) and called in turns, so the machine's drift falls on
both alike; ``max_cost_difference`` is the largest difference of the two
programs' costs.

Usage::

    .venv/bin/python perf/sincos.py
    .venv/bin/python perf/sincos.py --system pendulum-spring/k500 --rounds 30
    .venv/bin/python perf/sincos.py --around RUN/policies/policy_001.npz

The C library's ``sin`` is cheapest near 0: about an initial policy the pole
mostly hangs, about a swing-up it turns, and the saving is larger.

Run it alone on the machine.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from pathlib import Path
from unittest import mock

import jax
import jax.numpy as jnp
import numpy as np
from _output import print_results
from jax.flatten_util import ravel_pytree

from simpilco.engine import RBFPolicy, SaturatingCost
from simpilco.engine.residual import simplified_model
from simpilco.learners.initial_policy import _mean_costs
from simpilco.learners.strategies import strategy
from simpilco.sincos import sincos
from simpilco.systems import get_system

_LOOP = 2000


def _jax_sincos(x):
    return jnp.sin(x), jnp.cos(x)


def elementwise_ns(elements: int, repeats: int) -> dict:
    """Nanoseconds per element of each pair of functions, in a compiled loop of ``_LOOP``."""
    x = jnp.asarray(np.random.default_rng(0).uniform(-3.0, 3.0, elements))
    out = {}
    for name, pair in (("jnp.sin and jnp.cos", _jax_sincos), ("simpilco.sincos", sincos)):

        @jax.jit
        def loop(x, pair=pair):
            def body(_, y):
                s, c = pair(y)
                return 0.5 * y + s * c

            return jax.lax.fori_loop(0, _LOOP, body, x)

        loop(x).block_until_ready()
        times = []
        for _ in range(repeats):
            clock = time.perf_counter()
            loop(x).block_until_ready()
            times.append(time.perf_counter() - clock)
        out[name] = 1e9 * statistics.median(times) / (_LOOP * elements)
    return out


def population_ms(name: str, rounds: int, around: Path | None) -> dict:
    """Median ms of one population's scoring with the derivative's ``sincos`` and with XLA's."""
    system = get_system(name)
    policy = RBFPolicy.for_system(system, strategy("residual").default_centres(system))
    rng = np.random.default_rng(0)
    if around is None:
        start = policy.init_params(0, system.init_mean, np.eye(system.state_dim))
        flat, spread = np.asarray(ravel_pytree(start)[0]), 0.3
    else:
        with np.load(around) as saved:
            flat, spread = saved["candidate_params"][0], 0.1
    flats = jnp.asarray(flat + spread * rng.standard_normal((40, flat.size)))
    starts = jnp.asarray(np.vstack([system.init_mean, system.sample_initial_states(rng, 15)]))
    sat = SaturatingCost.from_spec(system.cost)
    physics = importlib.import_module(system.model.derivative.__module__)
    angles = tuple(system.angle_indices)

    def compiled():
        model = simplified_model(system.simplified_step)
        clock = time.perf_counter()
        lowered = _mean_costs.lower(model, policy, flats, starts, sat, system.horizon, angles)
        program = lowered.compile()
        return program, model, time.perf_counter() - clock

    programs = {}
    for variant in ("sincos", "jnp.sin and jnp.cos"):
        jax.clear_caches()
        if variant == "sincos":
            programs[variant] = compiled()
        else:
            with mock.patch.object(physics, "sincos", _jax_sincos):
                programs[variant] = compiled()
    times = {variant: [] for variant in programs}
    costs = {}
    for _ in range(rounds):
        for variant, (program, model, _) in programs.items():
            clock = time.perf_counter()
            costs[variant] = np.asarray(program(model, flats, starts, sat))
            times[variant].append(1e3 * (time.perf_counter() - clock))
    first, second = costs.values()
    return {
        "derivative_module": physics.__name__,
        "population_ms_median": {v: statistics.median(t) for v, t in times.items()},
        "compile_s": {v: programs[v][2] for v in programs},
        "max_cost_difference": float(np.max(np.abs(first - second))),
        "rounds": rounds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="cartpole-band/k25")
    parser.add_argument("--elements", type=int, default=640)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--around", type=Path, help="a policy file with candidate_params")
    args = parser.parse_args()
    print_results(
        {
            "benchmark": "sincos",
            "elementwise_ns_per_element": elementwise_ns(args.elements, args.repeats),
            "elements": args.elements,
            "population": {args.system: population_ms(args.system, args.rounds, args.around)},
            "around": None if args.around is None else str(args.around),
        }
    )


if __name__ == "__main__":
    main()
