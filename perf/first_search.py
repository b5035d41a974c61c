"""The first policy search's population and starts: its time and the real rollouts of its
policy. Prints JSON.

For each seed and each ``--variants`` entry ``STARTSxPOPULATION`` this runs the first search
of a ``residual`` run with that seed (the anchored CMA-ES with the run's seed and budget, on
the cost averaged over STARTS initial states, POPULATION candidates a generation, then the
refinement under the Gaussian propagation) and runs its policy ``--real-rollouts`` times on
the real system from noisy starts (the same starts for every variant). It prints the seconds
of CMA-ES and of the refinement, the simplified-model cost from the mean start, the refined
``J_f``, the share of real rollouts that succeed and their mean cost.

Usage::

    .venv/bin/python perf/first_search.py --system pendulum-spring/k500 \\
        --seeds 0,1,2,3,4 --variants 16x40,16x10,8x40
"""

from __future__ import annotations

import argparse
import time

import jax
from _output import print_results
from candidate_success import real_success

from simpilco.engine import RBFPolicy
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.context import derived_seed
from simpilco.learners.options import CMAOptions
from simpilco.learners.refinement import refine_under_propagation
from simpilco.learners.strategies import strategy
from simpilco.systems import get_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--system", default="pendulum-spring/k500")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--variants", default="16x40,16x10", help="STARTSxPOPULATION, ...")
    parser.add_argument("--real-rollouts", type=int, default=30)
    parser.add_argument("--centres", type=int, default=0, help="0: residual's default")
    args = parser.parse_args()
    system = get_system(args.system)
    centres = args.centres or strategy("residual").default_centres(system)
    policy = RBFPolicy.for_system(system, centres)
    defaults = CMAOptions()
    act = jax.jit(policy.__call__)  # compiled once for every variant
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for variant in args.variants.split(","):
            n_starts, popsize = (int(v) for v in variant.split("x"))
            clock = time.perf_counter()
            found = anchored_cma(
                system,
                policy,
                seed=derived_seed(seed, 0, "cma"),  # the first search's seeds in a run
                sigma=defaults.sigma,
                popsize=popsize,
                generations=defaults.generations,
                n_starts=n_starts,
            )
            cma_seconds = time.perf_counter() - clock
            refined = refine_under_propagation(
                system,
                policy,
                found,
                iterations=defaults.refine_iterations,
                seed=derived_seed(seed, 0, "refine"),
            )
            success, cost = real_success(
                system, policy, act, refined.policy.theta, args.real_rollouts, first_seed=1000
            )
            rows.append(
                {
                    "seed": seed,
                    "starts": n_starts,
                    "popsize": popsize,
                    "cma_seconds": round(cma_seconds, 1),
                    "refine_seconds": round(refined.seconds, 1),
                    "cma_cost": round(found.cost, 3),
                    "refined_J": round(refined.J_after, 3),
                    "real_success": success,
                    "real_cost": round(cost, 2),
                }
            )
    print_results(
        {"benchmark": "first search", "system": system.name, "centres": centres, "searches": rows}
    )


if __name__ == "__main__":
    main()
