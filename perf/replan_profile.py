"""Where one ``residual`` learning iteration spends its time, replayed from a run. Prints JSON.

For each ``--rollouts`` index ``i`` of the run (a real rollout made by an
optimised policy), this rebuilds iteration ``i`` from the run's own files,
as the learning loop does: the force fitted to the real rollouts before
``i``, the GP trained on what it leaves (from the previous policy file's
optimum), and the policy search from the policy that ran at ``i - 1``. It
then repeats that iteration's policy search (:meth:`Residual.improve`) in a
copy of the run, nothing written to the run itself, and reports per part of
the search (the L-BFGS from the previous policy, the replanned CMA-ES, the
continuation, the L-BFGS from its result, the sampled choice):

* ``seconds``: wall time, compilation included;
* ``compile_seconds`` and ``programs``: time in XLA compilation (or in reads
  from the persistent compilation cache) and the programs compiled;
* ``progress_steps``: optimiser iterations reported (L-BFGS iterations,
  CMA-ES generations);
* ``ms_per_step``: ``(seconds - compile_seconds) / progress_steps``.

Iterations replayed in one process share its compiled programs, as a run's
do. Run it alone on the machine, with ``SIMPILCO_JAX_CACHE=off`` to count
cold compilation.

Usage::

    SIMPILCO_JAX_CACHE=off .venv/bin/python perf/replan_profile.py RUN_DIR --rollouts 1,2
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

from _output import print_results
from _replay import iterations, replay_arguments, residual_run

from simpilco.learners.compile_watch import CompileWatch
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import SAMPLED_PARTS, WARM_PART
from simpilco.learners.strategies import strategy

FIRST_PART = WARM_PART
"""The first part :meth:`Residual.improve` announces."""


class PartReporter(Reporter):
    """A quiet :class:`Reporter` that books compilation and optimiser steps to the current part.

    A part begins with each detail the search announces that is not an
    optimiser's progress line (``LBFGS_PROGRESS``, ``CMA_PROGRESS``: they
    begin with ``"iteration"`` and ``"generation"``).
    """

    def __init__(self):
        super().__init__(quiet=True)
        self.part = FIRST_PART
        self.steps: dict[str, int] = defaultdict(int)
        self.compile_seconds: dict[str, float] = defaultdict(float)
        self.programs: dict[str, int] = defaultdict(int)

    def update(self, detail: str) -> None:
        if detail.startswith(("iteration", "generation")):
            self.steps[self.part] += 1
        else:
            self.part = detail
        super().update(detail)

    def compiled(self, program: str, seconds: float) -> None:
        self.compile_seconds[self.part] += seconds
        self.programs[self.part] += 1
        super().compiled(program, seconds)


def _parts(reporter: PartReporter, record: dict, warm_seconds: float) -> dict[str, dict]:
    """The table of the module docstring from the reporter's books and the search's record."""
    seconds = {part: record.get(key) for part, key in SAMPLED_PARTS.items()}
    seconds[FIRST_PART] = warm_seconds
    rows = {}
    for part in [*seconds, *(p for p in reporter.programs if p not in seconds)]:
        wall = seconds.get(part)
        compile_s = reporter.compile_seconds.get(part, 0.0)
        steps = reporter.steps.get(part, 0)
        row = {
            "seconds": None if wall is None else round(wall, 2),
            "compile_seconds": round(compile_s, 2),
            "programs": reporter.programs.get(part, 0),
            "progress_steps": steps,
        }
        if wall is not None and steps:
            row["ms_per_step"] = round(1000 * (wall - compile_s) / steps, 1)
        rows[part] = row
    return rows


def replay(path: Path, indices: list[int]) -> list[dict]:
    """One entry per replayed iteration of the ``residual`` run ``path`` (module docstring)."""
    reporter = PartReporter()
    entries = []
    with residual_run(path, reporter) as ctx, CompileWatch(reporter):
        reporter.part = "GP training"
        for it in iterations(ctx, indices):
            reporter.part = FIRST_PART
            clock = time.perf_counter()
            improvement = strategy("residual").improve(ctx, it.learned, it.gp, it.start, it.index)
            total = time.perf_counter() - clock
            record = improvement.metrics.get("replan", {})
            parts = _parts(reporter, record, record.get("seconds_lbfgs_warm", total))
            parts["GP training"] = parts.get("GP training", {}) | {
                "seconds": round(it.gp_seconds, 2)
            }
            entries.append(
                {
                    "rollout": it.index,
                    "gp_points": it.gp_points,
                    "policy_search_seconds": round(total, 1),
                    "chosen": record.get("chosen"),
                    "predicted_J": improvement.result.J,
                    "parts": parts,
                }
            )
            for book in (reporter.steps, reporter.compile_seconds, reporter.programs):
                book.clear()
            reporter.part = "GP training"
    return entries


def main() -> None:
    args = replay_arguments(__doc__.splitlines()[0]).parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    entries = replay(args.run, indices)
    print_results({"benchmark": "replan profile", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
