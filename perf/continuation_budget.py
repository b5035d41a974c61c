"""What the replan's continuation finds for its budget, replayed from a run. Prints JSON.

For each ``--rollouts`` index ``i`` of a ``residual`` run, this rebuilds
iteration ``i``'s corrected model and GP from the run's files (as
``perf/replan_profile.py`` does), runs that iteration's replanned CMA-ES
search once (its own seed), and then the continuation
(:func:`~simpilco.learners.refinement.refine_by_continuation`) from the
CMA-ES policy under each ``--variant``: a list of factors of ``S_0`` and the
L-BFGS iterations per stage, or ``run`` (the default), the run's own. For
each variant it prints the seconds and, per stage, the policy's mean cost
over the sampled rollouts of the corrected model plus the GP's mean that
``replan_select = "sampled"`` chooses with (the iteration's own starts):
``best`` is what the variant offers the choice. The first variant of the
first iteration includes compilation.

Usage::

    .venv/bin/python perf/continuation_budget.py RUN_DIR --rollouts 1,2 \\
        --variant 1e-4,0.01,0.05,0.1,0.15,0.2,0.3,0.4,0.5,0.7,1:100 \\
        --variant 1e-4,0.05,0.15,0.3,0.5,1:100
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from _output import print_results
from _replay import Iteration, iterations, replay_arguments, residual_run

from simpilco.learners.cma_start import cma_search
from simpilco.learners.initial_policy import sampled_costs
from simpilco.learners.progress import Reporter
from simpilco.learners.refinement import CONTINUATION_SCALES, refine_by_continuation
from simpilco.learners.replan import SAMPLED_STARTS, continuation_iterations, replan_generations
from simpilco.learners.residual import with_gp_mean


def parse_variant(text: str) -> tuple[tuple[float, ...], int]:
    """``"0.1,0.5,1:100"`` -> ``((0.1, 0.5, 1.0), 100)``."""
    scales, _, iterations = text.partition(":")
    return tuple(float(s) for s in scales.split(",")), int(iterations)


def budgets(path: Path, indices: list[int], variants: list[str]) -> list[dict]:
    """One entry per iteration of the ``residual`` run ``path`` (module docstring)."""
    entries = []
    with residual_run(path, Reporter(quiet=True)) as ctx:
        for it in iterations(ctx, indices):
            entries.append(_iteration_budgets(ctx, it, variants))
    return entries


def _iteration_budgets(ctx, it: Iteration, variants: list[str]) -> dict:
    """The entry of one rebuilt iteration ``it``."""
    options, learned, gp, index = ctx.config.options, it.learned, it.gp, it.index
    found = cma_search(
        ctx,
        dataclasses.replace(options.cma, generations=replan_generations(options)),
        learned.system,
        index,
    )
    starts = ctx.system.sample_initial_states(
        np.random.default_rng(ctx.seed(index, "sampled")), SAMPLED_STARTS
    )
    model = with_gp_mean(learned.system.simplified_step, gp.dynamics, ctx.angles)
    entry = {
        "rollout": index,
        "cma_sampled_cost": round(
            float(sampled_costs(model, ctx.system, ctx.policy, found.theta, starts)[0]), 3
        ),
        "variants": {},
    }
    for text in variants:
        if text == "run":
            scales, per_stage = CONTINUATION_SCALES, continuation_iterations(options)
        else:
            scales, per_stage = parse_variant(text)
        clock = time.perf_counter()
        stages = refine_by_continuation(
            learned.system,
            ctx.policy,
            found.theta,
            iterations=per_stage,
            method=options.residual_moments,
            seed=ctx.seed(index, "refine"),
            scales=scales,
        )
        seconds = time.perf_counter() - clock
        costs = sampled_costs(model, ctx.system, ctx.policy, np.stack(stages), starts)
        entry["variants"][text] = {
            "seconds": round(seconds, 1),
            "stage_costs": [round(float(c), 3) for c in costs],
            "best": round(float(costs.min()), 3),
        }
    return entry


def main() -> None:
    parser = replay_arguments(__doc__.splitlines()[0])
    parser.add_argument(
        "--variant",
        action="append",
        help="SCALES:ITERATIONS or run (the run's own), repeatable; default: run",
    )
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    entries = budgets(args.run, indices, args.variant or ["run"])
    print_results({"benchmark": "continuation budget", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
