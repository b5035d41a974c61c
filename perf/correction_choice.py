"""Would held-out one-step errors tell when to refit the model's masses and lengths? Prints JSON.

For each run directory and each ``--rollouts`` index ``i`` (the data before
rollout ``i``), this fits ``residual``'s correction both ways
(:func:`~simpilco.learners.correction.fit_correction`: the force alone, and
with ``calibrate``, the force and the simplified model's scales) and gives,
for each:

* ``held_out``: the mean squared one-step error, each coordinate scaled by the
  spread of the uncorrected model's errors over all the data, over ``--folds``
  contiguous time blocks of every rollout, each predicted by a fit to the rest;
* ``next``: the same error on rollout ``i`` (where the run has made it) of the
  fit to all the data before it: what the choice is for;
* the fitted scales.

Usage::

    .venv/bin/python perf/correction_choice.py RUN_DIR [RUN_DIR ...] --rollouts 1
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import numpy as np
from _output import print_results

from simpilco.learners.api import open_run
from simpilco.learners.correction import corrected_step, fit_correction
from simpilco.runs.layout import read_rollouts
from simpilco.systems import get_system

WAYS = {"force": False, "parameters": True}


def _errors(system, fit, trajectories) -> np.ndarray:
    """One-step errors ``(T, D)`` of the fitted model on ``trajectories``."""
    x = np.concatenate([s[:-1] for s, _ in trajectories])
    u = np.concatenate([c for _, c in trajectories])
    x_next = np.concatenate([s[1:] for s, _ in trajectories])

    def step(xi, ui):
        return corrected_step(system, fit.weights, xi, ui, log_scales=fit.log_scales)

    return x_next - np.asarray(jax.vmap(step)(x, u))


def _folds(trajectories, folds: int):
    """``(train, test)`` pairs: block ``k`` of ``folds`` contiguous time blocks of every
    trajectory held out, the pieces before and after it kept."""
    for k in range(folds):
        train, test = [], []
        for states, controls in trajectories:
            edges = np.linspace(0, len(controls), folds + 1).round().astype(int)
            a, b = edges[k], edges[k + 1]
            test.append((states[a : b + 1], controls[a:b]))
            if a > 0:
                train.append((states[: a + 1], controls[:a]))
            if b < len(controls):
                train.append((states[b:], controls[b:]))
        yield train, test


def choice(system, records, index: int, folds: int) -> dict:
    """The entry of rollout ``index`` of a run of ``system`` with rollouts ``records``
    (module docstring)."""
    before = [r.trajectory for r in records[:index]]
    fits = {name: fit_correction(system, before, calibrate=c) for name, c in WAYS.items()}
    # The uncorrected model's spread is the same for both fits.
    scale = np.maximum(fits["force"].error_std_before, 1e-6)
    entry = {"rollout": index}
    for name, calibrate in WAYS.items():
        held = []
        for train, test in _folds(before, folds):
            fold_fit = fit_correction(system, train, calibrate=calibrate)
            held.append(_errors(system, fold_fit, test) / scale)
        fit = fits[name]
        out = {
            "held_out": round(float(np.mean(np.concatenate(held) ** 2)), 5),
            "parameters": [(n, round(v, 4)) for n, v in fit.parameters],
        }
        if index < len(records):
            nxt = _errors(system, fit, [records[index].trajectory]) / scale
            out["next"] = round(float(np.mean(nxt**2)), 5)
        entry[name] = out
    entry["picks"] = min(WAYS, key=lambda n: entry[n]["held_out"])
    return entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="residual run directories")
    parser.add_argument("--rollouts", default="1", help="rollout indices, 1,2,...")
    parser.add_argument("--folds", type=int, default=5, help="time blocks a rollout")
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    entries = []
    for path in args.runs:
        run = open_run(path)
        system = get_system(run.config.system, **run.config.system_overrides)
        records = read_rollouts(path)
        entries += [
            {"run": str(path), **choice(system, records, i, args.folds)}
            for i in indices
            if i <= len(records)
        ]
    print_results({"benchmark": "correction choice", "folds": args.folds, "entries": entries})


if __name__ == "__main__":
    main()
