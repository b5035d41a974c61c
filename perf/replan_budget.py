"""How many generations does ``residual``'s replanned CMA-ES need? Prints JSON.

Reads a ``residual`` run directory that has at least one policy iteration:
the force fitted there (``policies/policy_001.npz``) gives the corrected
model of that iteration, and the run's seed gives the replan's CMA-ES seed.
On that model it runs the anchored search
(:func:`~simpilco.learners.anchored_search.anchored_cma`) once per
``--budgets`` entry, ``GENERATIONS[xRUNS][+EXTENSION]`` (``300x3``: 300 generations
over 3 runs, the default replan; ``300x3+600``: with up to 600 generations more for the
chosen run while its policy falls short of the success check, the search's
``extension``), one after the other in this process, and
reports each search's corrected-model cost from the mean start, its mean cost
over the 100 initial states the iteration's sampled choice drew
(``fresh_cost``) and the share of those whose rollout passes the success test
(``success_share``), its generations and its seconds (the first entry
includes the compilation). The population is the learner's
(:func:`~simpilco.learners.cma_start.with_popsize`: 40 on a cart-pole).
``--seeds K`` repeats every budget with ``K`` CMA-ES seeds, the run's own
first, and adds each budget's median share over them (``median_share``).

Usage::

    .venv/bin/python perf/replan_budget.py RUN_DIR
    .venv/bin/python perf/replan_budget.py RUN_DIR --budgets 900x3,300x3,300x1,150x1
    .venv/bin/python perf/replan_budget.py RUN_DIR --budgets 300x3,900x3,300x3+600 --seeds 3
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
from simpilco.learners.cma_start import with_popsize
from simpilco.learners.context import derived_seed
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs
from simpilco.learners.replan import SAMPLED_STARTS
from simpilco.systems import get_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--budgets", default="900x3,300x3,300x1,150x1")
    parser.add_argument("--seeds", type=int, default=1, help="CMA-ES seeds per budget")
    args = parser.parse_args()
    run = open_run(args.run_dir)
    config, options = run.config, run.config.options
    system = get_system(config.system, **config.system_overrides)
    saved = run.load_arrays("policies/policy_001.npz")
    corrected = CorrectedSystem.from_arrays(system, saved, options.held_force)
    policy = RBFPolicy.for_system(system, saved["centres"].shape[0])
    cma = with_popsize(options.cma, corrected, policy.n_centres)
    seeds = [derived_seed(config.seed, 1, "cma")]
    seeds += [derived_seed(config.seed, 1000 + k, "cma") for k in range(1, args.seeds)]
    draws = np.random.default_rng(derived_seed(config.seed, 1, "sampled"))
    starts = corrected.sample_initial_states(draws, SAMPLED_STARTS)
    model = simplified_model(corrected.simplified_step)
    searches, medians = [], {}
    for budget in args.budgets.split(","):
        planned, _, extension = budget.partition("+")
        generations, _, runs = planned.partition("x")
        shares = []
        for seed in seeds:
            clock = time.perf_counter()
            found = anchored_cma(
                corrected,
                policy,
                seed=seed,
                sigma=cma.sigma,
                popsize=cma.popsize,
                generations=int(generations),
                runs=int(runs or 3),
                extension=int(extension or 0),
            )
            succeeded = rollouts_succeed(model, system, policy, found.theta, starts)
            fresh = sampled_costs(model, system, policy, found.theta, starts)[0]
            shares.append(float(np.mean(succeeded)))
            searches.append(
                {
                    "budget": budget,
                    "seed": seed,
                    "cost": found.cost,
                    "fresh_cost": float(fresh),
                    "success_share": shares[-1],
                    "generations": found.generations,
                    "seconds": time.perf_counter() - clock,
                }
            )
        medians[budget] = float(np.median(shares))
    print_results(
        {
            "run_dir": str(args.run_dir),
            "system": system.name,
            "popsize": cma.popsize,
            "searches": searches,
            "median_share": medians,
        }
    )


if __name__ == "__main__":
    main()
