"""How many generations does ``residual``'s replanned CMA-ES need? Prints JSON.

Reads a ``residual`` run directory that has at least one policy iteration:
the force fitted there (``policies/policy_001.npz``) gives the corrected
model of that iteration, and the run's seed gives the replan's CMA-ES seed.
On that model it runs the anchored search
(:func:`~simpilco.learners.anchored_search.anchored_cma`) once per
``--budgets`` entry, ``GENERATIONS[xRUNS]`` (``300x3``: 300 generations over
3 runs, the default replan), one after the other in this process, and
reports each search's corrected-model cost from the mean start, its mean cost
over the 100 initial states the iteration's sampled choice drew
(``fresh_cost``) and the share of those whose rollout passes the success test
(``success_share``), its generations and its seconds (the first entry
includes the compilation).

Usage::

    .venv/bin/python perf/replan_budget.py RUN_DIR
    .venv/bin/python perf/replan_budget.py RUN_DIR --budgets 900x3,300x3,300x1,150x1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _output import print_results

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy
from simpilco.engine.residual import simplified_model
from simpilco.learners import open_run
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.context import derived_seed
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs
from simpilco.learners.replan import SAMPLED_STARTS
from simpilco.systems import get_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--budgets", default="900x3,300x3,300x1,150x1")
    args = parser.parse_args()
    run = open_run(args.run_dir)
    config, options = run.config, run.config.options
    system = get_system(config.system, **config.system_overrides)
    saved = run.load_arrays("policies/policy_001.npz")
    corrected = CorrectedSystem.from_arrays(system, saved, options.held_force)
    policy = RBFPolicy.for_system(system, saved["centres"].shape[0])
    seed = derived_seed(config.seed, 1, "cma")
    draws = np.random.default_rng(derived_seed(config.seed, 1, "sampled"))
    starts = corrected.sample_initial_states(draws, SAMPLED_STARTS)
    model = simplified_model(corrected.simplified_step)
    searches = []
    for budget in args.budgets.split(","):
        generations, _, runs = budget.partition("x")
        clock = time.perf_counter()
        found = anchored_cma(
            corrected,
            policy,
            seed=seed,
            sigma=options.cma.sigma,
            popsize=options.cma.popsize,
            generations=int(generations),
            runs=int(runs or 3),
        )
        searches.append(
            {
                "budget": budget,
                "cost": found.cost,
                "fresh_cost": float(sampled_costs(model, system, policy, found.theta, starts)[0]),
                "success_share": float(
                    np.mean(rollouts_succeed(model, system, policy, found.theta, starts))
                ),
                "generations": found.generations,
                "seconds": time.perf_counter() - clock,
            }
        )
    print_results({"run_dir": str(args.run_dir), "system": system.name, "searches": searches})


if __name__ == "__main__":
    main()
