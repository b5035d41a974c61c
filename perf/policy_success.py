"""How often the policy each learned iteration ran succeeds on the real system. Prints JSON.

For every ``residual`` (or other learner's) run directory given, and every
policy that made one of its recorded rollouts after the first (kind ``"policy"``), the share
of ``--real-rollouts`` rollouts of the real system from fresh seeds
(``100000 + k``, none of them the run's own) that pass the success test, as
:func:`candidate_success.real_success` judges them, beside the iteration's own
realised cost and what its sampled choice chose. Run directories of any version
the run format reads (version 0.1.0's included) can be compared this way: the
policies are scored by the current code on the same rollouts.

Usage::

    .venv/bin/python perf/policy_success.py RUN_DIR [RUN_DIR ...] --real-rollouts 50
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import jax
import numpy as np
from _output import print_results
from candidate_success import real_success
from jax.flatten_util import ravel_pytree

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy
from simpilco.learners import open_run
from simpilco.learners.loop import run_centres
from simpilco.learners.recording import stored_policy_params
from simpilco.systems import get_system


def run_policies(path: Path, rollouts: int) -> dict:
    """The entry of one run directory: each learned iteration's policy and its real success."""
    run = open_run(path)
    config = run.config
    system = get_system(config.system, **config.system_overrides)
    policy = RBFPolicy.for_system(system, run_centres(run, system))
    act = jax.jit(policy.__call__)  # compiled once for the run's policies
    metrics = run.load_metrics()
    iterations = []
    for record in run.load_rollouts():
        if record.kind != "policy":
            continue
        flat = np.asarray(ravel_pytree(stored_policy_params(run, record))[0])
        success, cost = real_success(system, policy, act, flat, rollouts)
        line = metrics[record.index]
        iterations.append(
            {
                "index": record.index,
                "chosen": line.get("replan", {}).get("chosen"),
                "realised_cost": round(float(line["realised_cost"]), 3),
                "real_success": success,
                "real_cost": round(cost, 3),
            }
        )
    shares = [it["real_success"] for it in iterations]
    return {
        "run": str(path),
        "iterations": iterations,
        "median_real_success": statistics.median(shares) if shares else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--real-rollouts", type=int, default=50, help="real rollouts a policy")
    args = parser.parse_args()
    runs = [run_policies(path, args.real_rollouts) for path in args.runs]
    print_results(
        {"benchmark": "policy success", "real_rollouts": args.real_rollouts, "runs": runs}
    )


if __name__ == "__main__":
    main()
