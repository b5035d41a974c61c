"""Continuing every CMA-ES run of ``residual``'s replan, replayed on a run. Prints JSON.

For each ``--rollouts`` index ``i`` of a ``residual`` run made with
``replan_continue = "chosen"``, this rebuilds iteration ``i`` from the run's
files (``perf/_replay.py``), runs its replanned CMA-ES search again with its
own seed (the run chosen by the success check must give the recorded ``cma``
candidate, or the script stops), and refines the policies of the search's other
runs by the same continuation. All candidates, the recorded ones and the new
ones, are scored as the sampled choice scores them (the corrected model plus
the GP's mean, the iteration's 100 starts). For the recorded choice
(``chosen``) and for the choice among all candidates (``every``) it gives the
sampled cost, ``model_success`` (the share of those rollouts that pass the
success test) and ``real_success``, the share of ``--real-rollouts`` rollouts
on the real system that pass it (as ``perf/candidate_success.py``).

Usage::

    .venv/bin/python perf/continue_every_run.py RUN_DIR --rollouts 1 --real-rollouts 20
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np
from _output import print_results
from _replay import Iteration, iterations, replay_arguments, residual_run
from candidate_success import policy_scores

from simpilco.learners.cma_start import cma_search
from simpilco.learners.initial_policy import sampled_costs
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import SAMPLED_STARTS, continuation, replan_generations
from simpilco.learners.residual import with_gp_mean


def every_run(ctx, it: Iteration, real_rollouts: int) -> dict:
    """The entry of iteration ``it`` (module docstring)."""
    options, index, system = ctx.config.options, it.index, ctx.system
    line = ctx.run.load_metrics()[index]
    names = list(line["replan"]["sampled_costs"])
    recorded = np.asarray(
        ctx.run.load_arrays(f"policies/policy_{index:03d}.npz")["candidate_params"]
    )
    cma = dataclasses.replace(options.cma, generations=replan_generations(options))
    clock = time.perf_counter()
    found = cma_search(ctx, cma, it.learned.system, index)
    if not np.allclose(found.theta, recorded[names.index("cma")], rtol=0, atol=1e-9):
        raise SystemExit(f"rollout {index}: the replayed CMA-ES search is not the run's")
    cma_seconds = time.perf_counter() - clock
    clock = time.perf_counter()
    others = [
        np.stack([theta, *continuation(ctx, it.learned.system, theta, index)])
        for theta in found.others
    ]
    continuation_seconds = time.perf_counter() - clock
    candidates = np.concatenate([recorded, *others])
    starts = system.sample_initial_states(
        np.random.default_rng(ctx.seed(index, "sampled")), SAMPLED_STARTS
    )
    model = with_gp_mean(it.learned.system.simplified_step, it.gp.dynamics, ctx.angles)
    costs = sampled_costs(model, system, ctx.policy, candidates, starts)
    act = jax.jit(ctx.policy.__call__)
    picks = {"chosen": names.index(line["replan"]["chosen"]), "every": int(np.argmin(costs))}
    choices = {
        rule: {
            "candidate": k,
            **policy_scores(ctx, model, candidates[k], starts, real_rollouts, act),
        }
        for rule, k in picks.items()
    }
    return {
        "rollout": index,
        "candidates": len(candidates),
        "cma_seconds": round(cma_seconds, 1),
        "continuation_seconds": round(continuation_seconds, 1),
        **choices,
    }


def main() -> None:
    parser = replay_arguments(__doc__.splitlines()[0])
    parser.add_argument("--real-rollouts", type=int, default=20, help="real rollouts a choice")
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    with residual_run(args.run, Reporter(quiet=True)) as ctx:
        if ctx.config.options.replan_continue != "chosen":
            raise SystemExit(f"{args.run}: its replan already continued every run")
        entries = [every_run(ctx, it, args.real_rollouts) for it in iterations(ctx, indices)]
    print_results({"benchmark": "continue every run", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
