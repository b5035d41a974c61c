"""What ``correction = "auto"`` chooses on recorded runs, each learned iteration replayed (JSON).

For each ``residual`` run directory (or benchmark directory, whose runs are found under it)
and each learned iteration, the rollouts that did not fail before it are fitted both ways by
:func:`~simpilco.learners.correction_choice.fit_chosen_correction`, as the learner does, and
the entry gives the share of the uncorrected one-step error variance each fit leaves, their
ratio and the choice; ``summary`` the smallest and largest ratio per system.

Usage::

    .venv/bin/python perf/correction_share.py BENCHMARK_OR_RUN_DIR [...]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from _output import print_results

from simpilco.learners.api import open_run
from simpilco.learners.correction_choice import fit_chosen_correction
from simpilco.runs import run_directories
from simpilco.runs.layout import read_rollouts
from simpilco.systems import get_system


def replay(path: Path) -> tuple[str, list[dict]]:
    """The system's name and an entry per learned iteration of the run at ``path``."""
    run = open_run(path)
    system = get_system(run.config.system, **run.config.system_overrides)
    records = read_rollouts(path)
    entries = []
    for index in range(1, len(records)):
        kept = [r.trajectory for r in records[:index] if not r.failed]
        if not kept:
            continue
        _, choice = fit_chosen_correction(system, kept, "auto")
        force, scaled = choice.unexplained_force, choice.unexplained_parameters
        entries.append(
            {
                "run": str(path),
                "before_rollout": index,
                "unexplained_force": force,
                "unexplained_parameters": scaled,
                "ratio": None if scaled is None else scaled / force,
                "chosen": choice.chosen,
            }
        )
    return run.config.system, entries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", type=Path, nargs="+", help="run or benchmark directories")
    args = parser.parse_args()
    entries, ratios = [], defaultdict(list)
    for path in (run for root in args.paths for run in run_directories(root)):
        system, found = replay(path)
        entries += found
        ratios[system] += [e["ratio"] for e in found if e["ratio"] is not None]
    summary = {
        name: {"iterations": len(r), "ratio_min": min(r), "ratio_max": max(r)}
        for name, r in ratios.items()
        if r
    }
    print_results({"benchmark": "correction share", "summary": summary, "entries": entries})


if __name__ == "__main__":
    main()
