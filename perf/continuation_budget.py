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

import argparse
import dataclasses
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from _output import print_results

from simpilco.learners.api import open_run
from simpilco.learners.cma_start import cma_search
from simpilco.learners.initial_policy import sampled_costs
from simpilco.learners.loop import learning_context
from simpilco.learners.model_fit import fit_dynamics_gp
from simpilco.learners.progress import Reporter
from simpilco.learners.recording import last_gp_optimum
from simpilco.learners.refinement import CONTINUATION_SCALES, refine_by_continuation
from simpilco.learners.replan import SAMPLED_STARTS
from simpilco.learners.residual import with_gp_mean
from simpilco.learners.strategies import strategy
from simpilco.runs.layout import read_rollouts
from simpilco.systems import get_system


def parse_variant(text: str) -> tuple[tuple[float, ...], int]:
    """``"0.1,0.5,1:100"`` -> ``((0.1, 0.5, 1.0), 100)``."""
    scales, _, iterations = text.partition(":")
    return tuple(float(s) for s in scales.split(",")), int(iterations)


def budgets(path: Path, indices: list[int], variants: list[str]) -> list[dict]:
    """One entry per iteration of the ``residual`` run ``path`` (module docstring)."""
    copy = Path(tempfile.mkdtemp()) / "run"
    shutil.copytree(path, copy)
    run = open_run(copy)
    system = get_system(run.config.system, **run.config.system_overrides)
    ctx = learning_context(run, system, Reporter(quiet=True))
    learner, options = strategy("residual"), ctx.config.options
    first = learner.first_policy(ctx)
    records = read_rollouts(copy)
    entries = []
    for index in indices:
        before = records[:index]
        usable = [(r.states, r.controls) for r in before if not r.failed]
        learned = learner.learn_model(ctx, first, usable)
        inputs, targets = learned.model.training_data(usable, ctx.angles)
        gp = fit_dynamics_gp(ctx, inputs, targets, index, last_gp_optimum(ctx.run, before))
        budget = options.replan_generations or options.cma.generations
        found = cma_search(
            ctx, dataclasses.replace(options.cma, generations=budget), learned.system, index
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
                scales, iterations = CONTINUATION_SCALES, max(options.cma.refine_iterations // 2, 1)
            else:
                scales, iterations = parse_variant(text)
            clock = time.perf_counter()
            stages = refine_by_continuation(
                learned.system,
                ctx.policy,
                found.theta,
                iterations=iterations,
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
        entries.append(entry)
    shutil.rmtree(copy.parent, ignore_errors=True)
    return entries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a residual run directory")
    parser.add_argument("--rollouts", default="1,2", help="rollout indices to replay")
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
