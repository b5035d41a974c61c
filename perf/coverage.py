"""How often do real states fall inside the learned model's predicted 2-sigma band? Prints JSON.

Every rollout of a learned policy is saved beside the policy that ran it, and
the policy file keeps what the model predicted for it before it ran: the
latent state's means and covariances and the dynamics GP's hyperparameters.
From these files (so runs of any version are judged alike) this computes, per
rollout, the share of its real states inside two bands
(:func:`simpilco.learners.recording.coverage_metrics`):

* ``observed``: the band of a recorded state, the latent band widened by the
  observation noise the GP's noise variance implies (half of it,
  :func:`simpilco.learners.model_fit.observation_noise`),
  ``m_t +- 2 sqrt(S_t,ii + sigma_i^2 / 2)`` (what a run records as ``coverage_2sigma``);
* ``latent``: the latent state's own band, ``m_t +- 2 sqrt(S_t,ii)``.

A calibrated Gaussian prediction covers about 95 %. Per learner and system it
gives the number of policy rollouts, the mean and median coverage, the lowest,
and how many rollouts were covered under half (badly overconfident).

Usage::

    .venv/bin/python perf/coverage.py bench/user bench/thesis
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from simpilco.learners.recording import coverage_metrics, stored_gp_optimum
from simpilco.runs import RunDirectoryError, read_run, run_directories

BANDS = ("observed", "latent")


def _runs(paths: list[str]):
    for root in paths:
        for path in run_directories(root):
            try:
                yield read_run(path)
            except RunDirectoryError as exc:
                print(f"skipped: {exc}", file=sys.stderr)


def rollout_coverage(run_path: Path, record) -> dict[str, float | None]:
    """Both bands' coverage of one policy rollout, from its policy file."""
    with np.load(run_path / record.policy_file) as policy:
        stored = dict(policy)
    entries = coverage_metrics(
        record,
        stored["predicted_means"],
        stored["predicted_covs"],
        stored_gp_optimum(stored),
    )
    return {"observed": entries["coverage_2sigma"], "latent": entries["coverage_2sigma_latent"]}


def summarise(values: list[float]) -> dict[str, float | int]:
    return {
        "mean": round(statistics.fmean(values), 4),
        "median": round(statistics.median(values), 4),
        "lowest": round(min(values), 4),
        "under_half": sum(v < 0.5 for v in values),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="benchmark or run directories")
    args = parser.parse_args()
    groups: dict[str, dict[str, list[float]]] = {}
    for run in _runs(args.paths):
        key = f"{run.learner['learner']} {run.learner['system']}"
        group = groups.setdefault(key, {band: [] for band in BANDS})
        for record in run.rollouts():
            if record.kind != "policy":
                continue
            for band, value in rollout_coverage(run.path, record).items():
                if value is not None:
                    group[band].append(value)
    results = {
        key: {"policy_rollouts": len(group["observed"])}
        | {band: summarise(values) for band, values in group.items() if values}
        for key, group in sorted(groups.items())
        if group["observed"]
    }
    print(json.dumps({"paths": args.paths, "coverage_2sigma": results}, indent=1))


if __name__ == "__main__":
    main()
