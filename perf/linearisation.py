"""How wrong is the residual learner's Gaussian propagation of the simplified model? Prints JSON.

Where is linearisation not good enough, and by how much? The
residual model is ``x' = f(x, u) + g(x, u)``; this isolates the part that
propagates the state distribution through ``f`` (``g = 0``), for the
policies the learners actually ran. For every policy found in the given
run directories (the initial policy in ``reference.npz`` and each
``policies/policy_*.npz``) on the run's own system (with ``f`` corrected by
the force the run fitted, where it fitted one):

* ``J_linearise`` and ``J_unscented``: the expected cost
  ``sum_{t=1}^H E[c(x_t)]`` of ``x_{t+1} = f(x_t, pi(x_t))``,
  ``x_0 ~ N(mu_0, S_0)``, by the two methods of :mod:`simpilco.engine.residual`;
* ``J_mc``: the same expectation by Monte Carlo, ``--samples`` draws of
  ``x_0`` pushed through the deterministic ``f`` and the same policy, with
  its standard error;
* per method, ``J - J_mc`` and the largest per-step error of the
  predicted tip-cost mean ``|E[c(x_t)] - mean_mc c(x_t)|``, the first step
  where it exceeds 0.1 (``None`` if never) — where the Gaussian stops
  describing the spread.

Per configuration, the medians and the largest values of these over its
policies. Compile time is not separated here: the figures are errors, not
speeds.

Usage::

    .venv/bin/python perf/linearisation.py docs/... bench/thesis/runs/residual
    .venv/bin/python perf/linearisation.py --samples 4000 RUN_DIR [RUN_DIR ...]

Every argument is a run directory or a folder searched for them
(``config.json`` beside ``metrics.jsonl``).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost, cost, evaluate_policy
from simpilco.engine.residual import METHODS
from simpilco.learners.config import LearnerConfig
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import simplified_rollout
from simpilco.learners.loop import run_centres
from simpilco.learners.refinement import simplified_propagation
from simpilco.runs import RunDirectory, run_directories
from simpilco.systems import get_system

_DIVERGED = 0.1
"""Per-step error of the expected cost above which the Gaussian is called wrong."""


def _policies(run: RunDirectory, system, unravel) -> list[tuple[str, RBFParams, object]]:
    """``(file, policy, model)``: ``model`` the system whose ``f`` the policy was optimised on
    (the corrected one, :mod:`simpilco.learners.correction`, where the run fitted a force)."""
    out = []
    reference = run.load_arrays("reference.npz")
    if reference is not None:
        out.append(("reference.npz", unravel(jnp.asarray(reference["theta"])), system))
    for file in sorted((run.path / "policies").glob("policy_*.npz")):
        stored = run.load_arrays(f"policies/{file.name}")
        params = RBFParams(*(jnp.asarray(stored[f]) for f in RBFParams._fields))
        model = system
        if "correction_weights" in stored:
            held = run.config.options.held_force
            model = CorrectedSystem.from_arrays(system, stored, held)
        out.append((file.name, params, model))
    return out


def _evaluate(system, policy, params, saturating, samples: int, seed: int) -> dict:
    angles = tuple(system.angle_indices)
    rng = np.random.default_rng(seed)
    x0 = rng.multivariate_normal(system.init_mean, system.init_cov, size=samples)
    rollout = jax.jit(jax.vmap(lambda x: simplified_rollout(system, policy, params, x)[0]))
    states = np.asarray(rollout(jnp.asarray(x0)))  # (samples, H+1, D)
    per_step = np.asarray(cost(saturating, jnp.asarray(states[:, 1:]), angles))  # (samples, H)
    totals = per_step.sum(axis=1)
    result = {
        "J_mc": float(totals.mean()),
        "J_mc_se": float(totals.std(ddof=1) / np.sqrt(samples)),
    }
    mc_step = per_step.mean(axis=0)
    for method in METHODS:
        pred = evaluate_policy(
            policy, params, *simplified_propagation(system, method), gradient=False
        ).prediction
        step_error = np.abs(np.asarray(pred.costs[1:]) - mc_step)
        beyond = np.flatnonzero(step_error > _DIVERGED)
        result[f"J_{method}"] = float(np.sum(pred.costs[1:]))
        result[f"error_{method}"] = result[f"J_{method}"] - result["J_mc"]
        result[f"max_step_error_{method}"] = float(step_error.max())
        result[f"first_bad_step_{method}"] = int(beyond[0]) + 1 if beyond.size else None
    return result


def _summary(rows: list[dict]) -> dict:
    out = {"policies": len(rows)}
    for method in METHODS:
        errors = [abs(r[f"error_{method}"]) for r in rows]
        out[f"median_abs_error_{method}"] = statistics.median(errors)
        out[f"max_abs_error_{method}"] = max(errors)
        out[f"median_max_step_error_{method}"] = statistics.median(
            r[f"max_step_error_{method}"] for r in rows
        )
    out["median_J_mc"] = statistics.median(r["J_mc"] for r in rows)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="run directories or folders holding them")
    parser.add_argument("--samples", type=int, default=2000, help="Monte Carlo draws of x_0")
    args = parser.parse_args()
    if args.samples < 2:
        parser.error(f"--samples must be >= 2, got {args.samples}")
    runs = [run for root in args.paths for run in run_directories(root)]
    if not runs:
        parser.error("no run directory (config.json) found under the given paths")
    started = time.perf_counter()
    per_run, by_system = [], {}
    for path in runs:
        run = RunDirectory.open(path, LearnerConfig.from_dict)
        config = run.config
        system = get_system(config.system, **config.system_overrides)
        policy = RBFPolicy.for_system(system, run_centres(run, system))
        _, unravel = ravel_pytree(policy.init_params(0, system.init_mean, system.init_cov))
        saturating = SaturatingCost.from_spec(system.cost)
        for name, params, model in _policies(run, system, unravel):
            row = _evaluate(model, policy, params, saturating, args.samples, config.seed)
            row.update(run=str(path), policy=name, system=config.system)
            per_run.append(row)
            by_system.setdefault(config.system, []).append(row)
            print(
                f"{config.system} {path.name} {name}: J_mc {row['J_mc']:.2f}, "
                f"linearise {row['J_linearise']:.2f}, unscented {row['J_unscented']:.2f}",
                file=sys.stderr,
            )
    report = {
        "machine": platform.platform(),
        "samples": args.samples,
        "seconds": time.perf_counter() - started,
        "configurations": {name: _summary(rows) for name, rows in by_system.items()},
        "policies": per_run,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
