"""How often do real states fall inside the learned model's predicted 2-sigma band? Prints JSON.

Every run directory under the given paths (benchmark directories or single
runs) records, for each rollout of a learned policy, ``coverage_2sigma``:
the share of the real states of that rollout inside the mean +- 2 sigma
band the model predicted for it before it ran. A calibrated Gaussian
prediction covers about 95 %. This gathers them per learner and system:
the number of policy rollouts, the mean and median coverage, the lowest,
and how many rollouts the model covered under half of (badly overconfident).

Usage::

    .venv/bin/python perf/coverage.py bench/user bench/thesis
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from simpilco.runs import RunDirectoryError, read_run


def _runs(paths: list[str]):
    for root in paths:
        for config in sorted(Path(root).rglob("config.json")):
            try:
                yield read_run(config.parent)
            except RunDirectoryError as exc:
                print(f"skipped: {exc}", file=sys.stderr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="benchmark or run directories")
    args = parser.parse_args()
    groups: dict[str, list[float]] = {}
    for run in _runs(args.paths):
        key = f"{run.learner['learner']} {run.learner['system']}"
        values = [m.details.get("coverage_2sigma") for m in run.metrics]
        groups.setdefault(key, []).extend(v for v in values if v is not None)
    results = {
        key: {
            "policy_rollouts": len(values),
            "mean": round(statistics.fmean(values), 4),
            "median": round(statistics.median(values), 4),
            "lowest": round(min(values), 4),
            "under_half": sum(v < 0.5 for v in values),
        }
        for key, values in sorted(groups.items())
        if values
    }
    print(json.dumps({"paths": args.paths, "coverage_2sigma": results}, indent=1))


if __name__ == "__main__":
    main()
