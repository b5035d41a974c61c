"""Cost of one CMA-ES generation on the simplified model, and of the search's start.

Prints one JSON object with, per configuration, the median milliseconds of
scoring one population (40 policies, each on deterministic rollouts from 16
initial states, :func:`~simpilco.learners.initial_policy.sampled_costs`)
after the search's start has compiled it; the median milliseconds pycma
itself spends on a generation of the anchored search (``ask`` and ``tell``
of 40 candidates in its dimension, the spread centres times the controls, on
one BLAS thread as in the search): what an ES compiled into the scoring
program could save at most; and the search's start: the programs
compiled and the seconds until the first generation has been scored
(:func:`~simpilco.learners.anchored_search.anchored_cma` with a 3-generation
budget).

Usage::

    .venv/bin/python perf/cma_generation.py
    .venv/bin/python perf/cma_generation.py --systems cartpole-band/k25 --repeats 20
    .venv/bin/python perf/cma_generation.py --systems cartpole-band/k25 --corrected RUN_DIR

``--corrected RUN_DIR`` (a ``residual`` run of the system) also scores the same population on
the corrected model the run fitted before its first learned iteration
(``policies/policy_001.npz``): the model that the replanned search's generations roll out.

Run it alone on the machine, with ``SIMPILCO_JAX_CACHE=off`` or a fresh
folder, so that the first call compiles.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cma
import numpy as np
from _output import print_results
from jax.flatten_util import ravel_pytree
from threadpoolctl import threadpool_limits

from simpilco.engine import RBFPolicy
from simpilco.engine.residual import simplified_model
from simpilco.learners import open_run
from simpilco.learners.anchored_search import anchored_cma, spread_centres
from simpilco.learners.compile_watch import compilations
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import sampled_costs
from simpilco.learners.strategies import strategy
from simpilco.systems import get_system


def _policy(system) -> RBFPolicy:
    """The RBF policy of ``residual`` at its default size for ``system``."""
    return RBFPolicy.for_system(system, strategy("residual").default_centres(system))


def generation_ms(name: str, repeats: int, corrected: Path | None = None) -> dict:
    system = get_system(name)
    scored = system
    if corrected is not None:
        run = open_run(corrected)
        saved = run.load_arrays("policies/policy_001.npz")
        scored = CorrectedSystem.from_arrays(system, saved, run.config.options.held_force)
    policy = _policy(system)
    rng = np.random.default_rng(0)
    start = policy.init_params(0, system.init_mean, np.eye(system.state_dim))
    flat = np.asarray(ravel_pytree(start)[0])
    flats = flat + 0.3 * rng.standard_normal((40, flat.size))
    starts = np.vstack([system.init_mean, system.sample_initial_states(rng, 15)])
    model = simplified_model(scored.simplified_step)
    sampled_costs(model, system, policy, flats, starts)
    times = []
    for _ in range(repeats):
        clock = time.perf_counter()
        sampled_costs(model, system, policy, flats, starts)
        times.append(1e3 * (time.perf_counter() - clock))
    key = "generation_ms_median" if corrected is None else "corrected_generation_ms_median"
    return {key: statistics.median(times), "repeats": repeats}


def pycma_ms(name: str, generations: int = 200) -> dict:
    """Median milliseconds of pycma's ``ask`` + ``tell`` in the anchored search's dimension."""
    system = get_system(name)
    centres = _policy(system).n_centres
    dimension = spread_centres(centres) * system.control_dim  # the spread centres' targets
    rng = np.random.default_rng(0)
    options = {"popsize": 40, "seed": 1, "verbose": -9}
    es = cma.CMAEvolutionStrategy(np.zeros(dimension), 1.0, options)
    times = []
    with threadpool_limits(1, user_api="blas"):
        for _ in range(generations):
            clock = time.perf_counter()
            candidates = es.ask()
            es.tell(candidates, rng.random(len(candidates)).tolist())
            times.append(1e3 * (time.perf_counter() - clock))
    return {"pycma_dimension": dimension, "pycma_ms_median": statistics.median(times)}


def search_start(name: str) -> dict:
    system = get_system(name)
    policy = _policy(system)
    first: list[float] = []
    clock = time.perf_counter()
    with compilations() as compiled:
        anchored_cma(
            system, policy, seed=1, sigma=1.0, popsize=40, generations=3,
            callback=lambda g, f: first.append(time.perf_counter() - clock) if g == 1 else None,
        )  # fmt: skip
    return {
        "first_generation_s": first[0],
        "programs_compiled": len(compiled),
        "compile_s": sum(seconds for _, seconds in compiled),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--systems", default="pendulum-spring/k100,cartpole-band/k25")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--corrected", type=Path, help="a residual run of the (one) system")
    args = parser.parse_args()
    out = {}
    for name in args.systems.split(","):
        out[name] = {**search_start(name), **generation_ms(name, args.repeats), **pycma_ms(name)}
        if args.corrected is not None:
            out[name] |= generation_ms(name, args.repeats, args.corrected)
    print_results({"benchmark": "CMA-ES generation and start", "cases": out})


if __name__ == "__main__":
    main()
