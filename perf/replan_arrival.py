"""A replanned search that pays for a fast arrival at the goal, replayed on a run. Prints JSON.

The saturating cost rewards the tip near its target however fast the pole
turns there, so a CMA-ES policy that spins through the top earns part of the
reward of one that stops there. This search cost adds a speed term:

.. math::  c_v(x) = 1 - \\exp\\big(-(\\|d(x) - d^*\\|^2 + (v\\,\\dot\\theta)^2) / (2 w^2)\\big),

one more row ``v e_k`` of the tip matrix (``k = --speed-index``, the pole's
angular velocity on the cart-pole) with target 0. For each ``--rollouts``
index ``i`` of a ``residual`` run made with ``replan_select = "sampled"`` it
rebuilds iteration ``i`` (``perf/_replay.py``) and, for each weight ``v`` of
``--speed-weights``, runs the replan's anchored CMA-ES (the run's seed and
budget) on ``c_v`` and the rest of the replan as the learner does
(continuation, L-BFGS with the GP, the sampled choice on the true cost, the
recorded ``warm`` candidate among the candidates). It prints, for the CMA-ES
policy and for the choice: the sampled cost and ``model_success`` (the
corrected model plus the GP's mean, the iteration's 100 starts) and
``real_success`` over ``--real-rollouts`` rollouts of the real system; the
run's own choice the same way.

Usage::

    .venv/bin/python perf/replan_arrival.py RUN_DIR --rollouts 1 --speed-weights 0.1
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np
from _output import print_results
from _replay import Iteration, iterations, replay_arguments, residual_run
from candidate_success import policy_scores

from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.policy_search import evaluate
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import (
    SAMPLED_STARTS,
    choose_among_continued,
    replan_generations,
)
from simpilco.learners.residual import with_gp_mean


def speed_cost(spec, weight: float, index: int):
    """``spec`` with the row ``weight * e_index`` added to its tip matrix, target 0."""
    row = np.zeros((1, spec.tip_matrix.shape[1]))
    row[0, index] = weight
    return dataclasses.replace(
        spec,
        tip_matrix=np.vstack([spec.tip_matrix, row]),
        target=np.append(spec.target, 0.0),
    )


def arrival(ctx, it: Iteration, weights: list[float], speed_index: int, rollouts: int) -> dict:
    """The entry of iteration ``it`` (module docstring)."""
    options, index = ctx.config.options, it.index
    line = ctx.run.load_metrics()[index]
    names = list(line["replan"]["sampled_costs"])
    recorded = np.asarray(
        ctx.run.load_arrays(f"policies/policy_{index:03d}.npz")["candidate_params"]
    )
    starts = ctx.system.sample_initial_states(
        np.random.default_rng(ctx.seed(index, "sampled")), SAMPLED_STARTS
    )
    act = jax.jit(ctx.policy.__call__)
    dynamics = it.gp.dynamics
    model = with_gp_mean(it.learned.system.simplified_step, dynamics, ctx.angles)

    def scores(flat) -> dict:
        return policy_scores(ctx, model, flat, starts, rollouts, act)

    warm = evaluate(
        ctx, it.learned.model, dynamics, ctx.params_from_vector(recorded[names.index("warm")])
    )
    chosen = line["replan"]["chosen"]
    entry = {
        "rollout": index,
        "recorded": {
            "chosen": chosen,
            **scores(recorded[names.index(chosen)]),
        },
    }
    for weight in weights:
        clock = time.perf_counter()
        found = anchored_cma(
            it.learned.system,
            ctx.policy,
            seed=ctx.seed(index, "cma"),
            sigma=options.cma.sigma,
            popsize=options.cma.popsize,
            generations=replan_generations(options),
            cost=speed_cost(ctx.system.cost, weight, speed_index),
        )
        cma_seconds = time.perf_counter() - clock
        replanned = choose_among_continued(ctx, it.learned, dynamics, warm, found, {}, index)
        pick = replanned.record["chosen"]
        pick_names = list(replanned.record["sampled_costs"])
        entry[f"v={weight:g}"] = {
            "cma_seconds": round(cma_seconds, 1),
            "search_seconds": round(time.perf_counter() - clock, 1),
            "cma": scores(found.theta),
            "chosen": pick,
            "choice": scores(replanned.candidates[pick_names.index(pick)]),
        }
    return entry


def main() -> None:
    parser = replay_arguments(__doc__.splitlines()[0])
    parser.add_argument("--speed-weights", default="0.1", help="comma-separated weights v")
    parser.add_argument("--speed-index", type=int, default=2, help="state coordinate k")
    parser.add_argument("--real-rollouts", type=int, default=20, help="real rollouts a policy")
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    weights = [float(w) for w in args.speed_weights.split(",")]
    with residual_run(args.run, Reporter(quiet=True)) as ctx:
        if ctx.config.options.replan_select != "sampled":
            raise SystemExit(f"{args.run}: its replan does not choose on sampled rollouts")
        entries = [
            arrival(ctx, it, weights, args.speed_index, args.real_rollouts)
            for it in iterations(ctx, indices)
        ]
    print_results(
        {"benchmark": "replan arrival speed", "run": str(args.run), "iterations": entries}
    )


if __name__ == "__main__":
    main()
