"""How the replanned CMA-ES policy of ``residual`` does from other initial states than the mean.

Each learned iteration's CMA-ES search on the corrected model ``f_W``
minimises the mean cost over 16 fixed initial states (the mean of the
initial distribution and 15 draws; ``fitted`` here, drawn again from the
search's seed by :func:`~simpilco.learners.anchored_search.search_draws`) and
records ``cma_cost``, the cost of its policy's rollout from the mean alone
(``metrics.jsonl``). The sampled choice
then scores the same policy over 100 other draws of the initial state, on
``f_W`` plus the GP's mean (``sampled_costs["cma"]``). This script scores it a
third way, on ``f_W`` alone from the choice's 100 starts (drawn from the same
seed stream), which separates the two differences:

* ``from_mean`` and ``fitted`` against ``fresh`` (``f_W``, 100 draws): how much
  the policy depends on where the rollout starts, and whether it does better
  from the starts it was fitted on;
* ``fresh`` against ``with_gp_mean`` (the run's record): the GP's mean, which
  the search leaves out.

``fresh_success`` is the share of the ``fresh`` rollouts that pass the success
test. Nothing is refitted: the corrected model is rebuilt from the policy file
(:meth:`~simpilco.learners.correction.CorrectedSystem.from_arrays`), and its
cost from the mean must be the recorded ``cma_cost``.

Usage::

    .venv/bin/python perf/search_generalisation.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np
from _output import print_results
from _replay import residual_run

from simpilco.engine.residual import simplified_model
from simpilco.learners.anchored_search import search_draws
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import SAMPLED_STARTS


def iteration_scores(ctx, index: int, line: dict) -> dict:
    """The CMA-ES candidate of iteration ``index`` scored the three ways (module docstring)."""
    system, run = ctx.system, ctx.run
    stored = run.load_arrays(f"policies/policy_{index:03d}.npz")
    flat = np.asarray(stored["candidate_params"])[0]  # the candidates start with the CMA-ES one
    corrected = CorrectedSystem.from_arrays(system, stored, ctx.config.options.held_force)
    starts = system.sample_initial_states(
        np.random.default_rng(ctx.seed(index, "sampled")), SAMPLED_STARTS
    )
    alone = simplified_model(corrected.simplified_step)
    replan = line["replan"]
    fitted = search_draws(corrected, ctx.seed(index, "cma")).starts
    from_mean = float(sampled_costs(alone, system, ctx.policy, flat, fitted[:1])[0])
    if not np.isclose(from_mean, replan["cma_cost"], rtol=1e-9):  # the model rebuilt is the run's
        raise SystemExit(
            f"rollout {index}: cost from the mean {from_mean}, recorded {replan['cma_cost']}"
        )
    return {
        "rollout": index,
        "from_mean": replan["cma_cost"],
        "fitted": float(sampled_costs(alone, system, ctx.policy, flat, fitted)[0]),
        "fresh": float(sampled_costs(alone, system, ctx.policy, flat, starts)[0]),
        "with_gp_mean": replan["sampled_costs"]["cma"],
        "fresh_success": float(np.mean(rollouts_succeed(alone, system, ctx.policy, flat, starts))),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="residual run directories")
    args = parser.parse_args()
    entries = []
    for path in args.runs:
        with residual_run(path, Reporter(quiet=True)) as ctx:
            for index, line in enumerate(ctx.run.load_metrics()):
                if "replan" in line and "sampled_costs" in line["replan"]:
                    entries.append({"run": str(path), **iteration_scores(ctx, index, line)})
    keys = ("from_mean", "fitted", "fresh", "with_gp_mean", "fresh_success")
    medians = {k: statistics.median(e[k] for e in entries) for k in keys}
    print_results(
        {
            "benchmark": "search generalisation",
            "iterations": len(entries),
            "medians": medians,
            "entries": entries,
        }
    )


if __name__ == "__main__":
    main()
