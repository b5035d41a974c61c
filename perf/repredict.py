"""Would another model have predicted the policies that ran better? Prints JSON.

A ``residual`` run's policy files keep what each policy was optimised on: its
parameters and the GP optimum of that iteration. For each policy rollout of
the runs under the given paths, this rebuilds that iteration's model from the
real rollouts before it (the fitted force and the GP posterior with the
stored hyperparameters, no new fit), predicts the *same* policy under each
variant of the model, and judges every prediction against the real rollout
that followed (:func:`simpilco.learners.recording.coverage_metrics`): the
predicted ``J`` against the realised cost, and the share of real states inside
the 2-sigma band of an observation and of the latent state. The variants:

* ``latent``: the policy acts on the latent state (PILCO's propagation);
* ``noisy``: it acts on the state plus the observation noise the GP implies
  (``noisy_observations``);
* ``noisy-unscented``: as ``noisy``, with the simplified model moment-matched by
  the unscented transform instead of linearisation;
* ``noisy-floored``: as ``noisy``, with each output's GP signal standard deviation
  raised to at least the spread of the uncorrected model's one-step errors on the
  data (``correction.error_std_before``): a GP that, away from the data, is as unsure
  as the simplified model is wrong.

The variant a run was made with must reproduce its own saved prediction; the
``as_run_J`` entry is the check. The same policies under each model separate
what the model predicts from what the search chose.

Usage::

    .venv/bin/python perf/repredict.py bench/user/runs/residual/mountain-car
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from _output import print_results

from simpilco.engine import RBFParams, make_data, posterior
from simpilco.engine.sparse_gp import fitc_posterior
from simpilco.learners.api import open_run
from simpilco.learners.context import LearningContext
from simpilco.learners.loop import learning_context, model_of
from simpilco.learners.model_fit import gp_padding, observation_noise
from simpilco.learners.policy_search import evaluate
from simpilco.learners.progress import Reporter
from simpilco.learners.recording import coverage_metrics, stored_gp_optimum
from simpilco.learners.strategies import strategy
from simpilco.runs import RunDirectoryError, read_run, run_directories
from simpilco.runs.layout import read_rollouts
from simpilco.systems import get_system

VARIANTS = {
    "latent": {"noisy": False, "method": "linearise"},
    "noisy": {"noisy": True, "method": "linearise"},
    "noisy-unscented": {"noisy": True, "method": "unscented"},
    "noisy-floored": {"noisy": True, "method": "linearise", "floored": True},
}


def _context(path: Path) -> LearningContext:
    run = open_run(path)
    system = get_system(run.config.system, **run.config.system_overrides)
    return learning_context(run, system, Reporter(quiet=True))


def _posteriors(ctx, stored, hyper, inputs, targets, correction):
    """The iteration's GP posterior with the stored optimum ``hyper``, and the floored one
    (``None`` without a fitted force or for a sparse GP)."""
    data = make_data(inputs, targets, gp_padding(len(inputs), ctx.system.horizon))
    if "gp_inducing" in stored:
        return fitc_posterior(data, hyper, stored["gp_inducing"]), None
    if correction is None:
        return posterior(data, hyper), None
    spread = np.asarray(correction["error_std_before"])
    floor = np.maximum(np.exp(np.asarray(hyper.log_signal_std)), spread)
    return posterior(data, hyper), posterior(data, hyper._replace(log_signal_std=np.log(floor)))


def repredict_run(path: Path) -> list[dict]:
    """One entry per policy rollout of the ``residual`` run ``path``."""
    ctx = _context(path)
    if ctx.config.learner != "residual":
        return []
    options = ctx.config.options
    run_variant = (getattr(options, "noisy_observations", False), options.residual_moments)
    learner = strategy("residual")
    records = read_rollouts(path)
    metrics = {m.rollout: m.details for m in read_run(path).metrics}
    rows = []
    for record in records:
        if record.kind != "policy":
            continue
        learned, inputs, targets = model_of(learner, ctx, None, records[: record.index])
        stored = ctx.run.load_arrays(record.policy_file)
        correction = metrics[record.index].get("correction")
        hyper = stored_gp_optimum(stored)
        gp, floored = _posteriors(ctx, stored, hyper, inputs, targets, correction)
        params = RBFParams(*(stored[name] for name in RBFParams._fields))
        noise = observation_noise(hyper)
        realised = float(np.nansum(ctx.system.cost_of(record.states)[1:]))
        row = {"rollout": record.index, "realised_cost": round(realised, 3)}
        for name, variant in VARIANTS.items():
            model_gp = floored if variant.get("floored") else gp
            if model_gp is None:
                continue
            frame = replace(
                learned.model,
                method=variant["method"],
                observation_noise=noise if variant["noisy"] else None,
            )
            result = evaluate(ctx, frame, model_gp, params)
            prediction = result.prediction
            entries = coverage_metrics(record, prediction.means, prediction.covs, hyper)
            row[name] = {
                "J": round(result.J, 3),
                "observed": round(entries["coverage_2sigma"], 4),
                "latent": round(entries["coverage_2sigma_latent"], 4),
            }
            if not variant.get("floored") and (variant["noisy"], variant["method"]) == run_variant:
                row["as_run_J"] = {"saved": round(float(stored["predicted_J"]), 3), "variant": name}
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="benchmark or run directories")
    args = parser.parse_args()
    results = {}
    for root in args.paths:
        for path in run_directories(root):
            try:
                rows = repredict_run(path)
            except RunDirectoryError as exc:
                print(f"skipped: {exc}", file=sys.stderr)
                continue
            if rows:
                results[str(path)] = rows
    print_results(results)


if __name__ == "__main__":
    main()
