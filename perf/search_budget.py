"""What the first policy search finds for its budget of CMA-ES generations. Prints JSON.

Runs the anchored search (:func:`~simpilco.learners.anchored_search.anchored_cma`,
the first search of ``residual`` and ``difference`` on a system with a goal
state) on the simplified model once per ``--budgets`` entry (generations over
the search's 3 runs) and seed, with each seed's CMA-ES seed in a run. For each it
prints the cost of the chosen policy's simplified rollout from the mean start,
the share of 50 other starts from the initial distribution whose simplified
rollout succeeds, and the seconds (the first search of the process includes
the compilation of its programs).

Usage::

    .venv/bin/python perf/search_budget.py
    .venv/bin/python perf/search_budget.py --system cartpole-band/k25 \\
        --budgets 900,450,300 --seeds 0,1,2
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _output import print_results

from simpilco.engine import RBFPolicy
from simpilco.engine.residual import simplified_model
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.context import derived_seed
from simpilco.learners.initial_policy import rollouts_succeed
from simpilco.learners.strategies import strategy
from simpilco.systems import get_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--system", default="cartpole-band/k25")
    parser.add_argument("--budgets", default="900,450,300")
    parser.add_argument("--seeds", default="0,1,2")
    args = parser.parse_args()
    system = get_system(args.system)
    policy = RBFPolicy.for_system(system, strategy("residual").default_centres(system))
    starts = system.sample_initial_states(np.random.default_rng(12345), 50)
    model = simplified_model(system.simplified_step)
    searches = []
    for budget in (int(b) for b in args.budgets.split(",")):
        rows = []
        for seed in (int(s) for s in args.seeds.split(",")):
            clock = time.perf_counter()
            found = anchored_cma(
                system,
                policy,
                seed=derived_seed(seed, 0, "cma"),  # the first search's seed in a run
                sigma=1.0,
                popsize=40,
                generations=budget,
            )
            seconds = time.perf_counter() - clock
            rows.append(
                {
                    "seed": seed,
                    "cost": round(found.cost, 3),
                    "success_share": float(
                        np.mean(rollouts_succeed(model, system, policy, found.theta, starts))
                    ),
                    "seconds": round(seconds, 1),
                }
            )
        searches.append(
            {
                "budget": budget,
                "median_cost": statistics.median(r["cost"] for r in rows),
                "median_success_share": statistics.median(r["success_share"] for r in rows),
                "median_seconds": statistics.median(r["seconds"] for r in rows),
                "runs": rows,
            }
        )
    print_results({"benchmark": "first search budget", "system": system.name, "searches": searches})


if __name__ == "__main__":
    main()
