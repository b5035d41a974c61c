"""What objective makes ``residual``'s replanned CMA-ES find policies that work from most starts?
Prints JSON.

Rebuilds one iteration of a ``residual`` run (the force and GP the loop would
fit before rollout ``--rollout``; it may be the run's next rollout) and runs
the replan's anchored CMA-ES (:func:`~simpilco.learners.anchored_search.anchored_cma`,
the run's seed, popsize, step size and ``replan_generations``) once per
``--variants`` entry, ``OBJECTIVE:STARTS[:GENERATIONS]``:

* ``corrected``: the cost on the corrected simplified model ``f_W`` alone, as
  the learner searches;
* ``gp-mean``: the cost on ``f_W`` plus the GP's posterior mean, the model the
  sampled choice scores candidates with (:func:`~simpilco.learners.residual.with_gp_mean`);

``STARTS`` is the number of initial states the cost averages over (the
learner's 16), ``GENERATIONS`` the search's budget over its 3 runs (the run's
``replan_generations`` when left out). For each search it prints its seconds
and generations and, for the policy it returns (before any refinement):

* ``cost``: its rollout's cost from the mean start on the model it searched
  (the replan record's ``cma_cost`` for the learner's own variant);
* ``sampled_cost`` and ``model_success``: the mean cost and the share of
  successful rollouts of ``f_W`` plus the GP mean from the sampled choice's
  100 starts;
* ``real_success`` and ``real_cost`` over ``--real-rollouts`` rollouts of the
  real system.

Usage::

    .venv/bin/python perf/replan_objective.py RUN_DIR --rollout 1
    .venv/bin/python perf/replan_objective.py RUN_DIR --variants corrected:16,gp-mean:16
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np
from _output import print_results
from _replay import iterations, residual_run
from candidate_success import real_success

from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import SAMPLED_STARTS, replan_generations
from simpilco.learners.residual import with_gp_mean

OBJECTIVES = ("corrected", "gp-mean")


class _PlusGPMean(CorrectedSystem):
    """A corrected system whose simplified step also adds the GP's posterior mean."""

    def __init__(self, corrected: CorrectedSystem, gp, angles):
        super().__init__(corrected.base, corrected.weights, corrected.held)
        self._gp, self._angles = gp, tuple(angles)

    @property
    def simplified_step(self):
        return with_gp_mean(super().simplified_step, self._gp, self._angles)


def _variants(text: str) -> list[tuple[str, int, int]]:
    """``(objective, starts, generations)`` of each entry; generations 0: the run's own."""
    out = []
    for entry in text.split(","):
        objective, *numbers = entry.split(":")
        if (
            objective not in OBJECTIVES
            or not 1 <= len(numbers) <= 2
            or not all(n.isdigit() for n in numbers)
            or int(numbers[0]) < 2
        ):
            raise SystemExit(
                f"--variants: {entry!r} is not OBJECTIVE:STARTS[:GENERATIONS], OBJECTIVE one of "
                f"{OBJECTIVES}, STARTS >= 2"
            )
        out.append((objective, int(numbers[0]), int(numbers[1]) if len(numbers) > 1 else 0))
    return out


def replan_objectives(
    path: Path, rollout: int, variants: list[tuple[str, int, int]], real_rollouts: int
) -> list[dict]:
    """One entry per ``(objective, starts, generations)`` of ``variants`` (module docstring;
    ``generations`` 0: the run's ``replan_generations``)."""
    searches = []
    with residual_run(path, Reporter(quiet=True)) as ctx:
        (it,) = iterations(ctx, [rollout])
        options = ctx.config.options
        corrected = it.learned.system
        with_mean = _PlusGPMean(corrected, it.gp.dynamics, ctx.angles)
        starts = ctx.system.sample_initial_states(
            np.random.default_rng(ctx.seed(it.index, "sampled")), SAMPLED_STARTS
        )
        scoring = with_mean.simplified_step
        act = jax.jit(ctx.policy.__call__)
        own = replan_generations(options)
        for objective, n_starts, generations in variants:
            clock = time.perf_counter()
            found = anchored_cma(
                corrected if objective == "corrected" else with_mean,
                ctx.policy,
                seed=ctx.seed(it.index, "cma"),
                sigma=options.cma.sigma,
                popsize=options.cma.popsize,
                generations=generations or own,
                n_starts=n_starts,
            )
            seconds = time.perf_counter() - clock
            flat = found.theta
            ok = rollouts_succeed(scoring, ctx.system, ctx.policy, flat, starts)
            real, real_cost = real_success(ctx.system, ctx.policy, act, flat, real_rollouts)
            sampled = sampled_costs(scoring, ctx.system, ctx.policy, flat, starts)[0]
            searches.append(
                {
                    "objective": objective,
                    "starts": n_starts,
                    "seconds": round(seconds, 1),
                    "generations": found.generations,
                    "cost": found.cost,
                    "sampled_cost": round(float(sampled), 3),
                    "model_success": float(np.mean(ok)),
                    "real_success": real,
                    "real_cost": round(real_cost, 3),
                }
            )
    return searches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a residual run directory")
    parser.add_argument("--rollout", type=int, default=1, help="the iteration to rebuild")
    parser.add_argument("--variants", default="corrected:16,corrected:48,gp-mean:16")
    parser.add_argument("--real-rollouts", type=int, default=20)
    args = parser.parse_args()
    searches = replan_objectives(
        args.run, args.rollout, _variants(args.variants), args.real_rollouts
    )
    print_results(
        {
            "benchmark": "replan objective",
            "run": str(args.run),
            "rollout": args.rollout,
            "searches": searches,
        }
    )


if __name__ == "__main__":
    main()
