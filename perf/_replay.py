"""Iterations of a ``residual`` run rebuilt from its files, for the replay scripts.

The learning loop's own steps, on a copy of the run (nothing is written to the
run itself): the force fitted to the real rollouts before rollout ``i``, the
GP trained on what it leaves from the previous policy file's optimum, and the
policy that ran at ``i - 1`` as the search's start.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simpilco.learners.api import open_run
from simpilco.learners.context import LearningContext
from simpilco.learners.loop import learning_context, model_of
from simpilco.learners.model_fit import FittedGP, fit_dynamics_gp
from simpilco.learners.progress import Reporter
from simpilco.learners.recording import last_gp_optimum, latest_policy_params
from simpilco.learners.strategies import strategy
from simpilco.learners.strategies.protocol import LearnedModel
from simpilco.runs.layout import read_rollouts
from simpilco.systems import get_system


@dataclass(frozen=True)
class Iteration:
    """Iteration ``index`` of a run as the loop had it before its policy search."""

    index: int
    learned: LearnedModel
    gp: FittedGP
    gp_points: int
    gp_seconds: float
    start: Any


@contextmanager
def residual_run(path: Path, reporter: Reporter) -> Iterator[LearningContext]:
    """The learning context of a copy of the ``residual`` run ``path``; the copy is removed
    afterwards."""
    copy = Path(tempfile.mkdtemp()) / "run"
    shutil.copytree(path, copy)
    try:
        run = open_run(copy)
        system = get_system(run.config.system, **run.config.system_overrides)
        ctx = learning_context(run, system, reporter)
        if ctx.config.learner != "residual":
            raise SystemExit(f"{path}: a {ctx.config.learner} run; this replays residual runs")
        yield ctx
    finally:
        shutil.rmtree(copy.parent, ignore_errors=True)


def iterations(ctx: LearningContext, indices: list[int]) -> Iterator[Iteration]:
    """Each iteration ``i`` of ``indices``, rebuilt when the caller asks for it; ``i`` may be
    the run's next rollout, one the run has not made yet."""
    learner = strategy("residual")
    first = learner.first_policy(ctx)  # read back from reference.npz: no search
    records = read_rollouts(ctx.run.path)
    for index in indices:
        made = 0 < index < len(records) and records[index].kind == "policy"
        if not (made or 0 < index == len(records)):
            raise SystemExit(
                f"rollout {index} of the run was neither made by an optimised policy "
                "nor is it the run's next one"
            )
        before = records[:index]
        clock = time.perf_counter()
        learned, inputs, targets = model_of(learner, ctx, first, before)
        gp = fit_dynamics_gp(ctx, inputs, targets, index, last_gp_optimum(ctx.run, before))
        seconds = time.perf_counter() - clock
        start = latest_policy_params(ctx.run, before, first.params)
        yield Iteration(index, learned, gp, int(len(inputs)), seconds, start)


def replay_arguments(description: str) -> argparse.ArgumentParser:
    """The arguments both replay scripts take: the run and ``--rollouts``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("run", type=Path, help="a residual run directory")
    parser.add_argument("--rollouts", default="1,2", help="rollout indices to replay, 1,2,...")
    return parser
