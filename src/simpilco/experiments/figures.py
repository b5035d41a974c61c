"""The report's figures: a representative seed's rollout as the thesis draws it, and
the learning curves of each configuration."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simpilco.experiments.collect import RunData
from simpilco.learners import plots
from simpilco.learners.config import LearnerConfig
from simpilco.runs import RunDirectory, RunDirectoryError
from simpilco.systems import System, get_system

__all__ = ["learning_figure", "representative", "rollout_figure", "slug", "thesis_coordinates"]


def slug(system: str) -> str:
    """``system`` as part of a file name."""
    return system.replace("/", "-")


def thesis_coordinates(system: System) -> list[int]:
    """State coordinates as in the thesis' figures.

    Figures 4.2-4.4 (pendulum) show the angle; Figures 4.6-4.8 (cart-pole)
    the cart position and velocity, then the pole angle and angular velocity.
    """
    if system.state_dim == 2:
        return list(system.angle_indices)
    angle = system.angle_indices[0]
    return [0, 1, angle, *(i for i in range(2, system.state_dim) if i != angle)]


def representative(runs: list[RunData]) -> RunData:
    """The seed at the median of rollouts to success (then of wall time); lower seed on ties."""
    ordered = sorted(runs, key=lambda r: (r.to_success(), r.summary.wall_seconds))
    return ordered[(len(ordered) - 1) // 2]


def rollout_figure(run: RunData, figures: Path) -> tuple[Path, str] | None:
    """The representative seed's first successful rollout (else its last one), thesis-style.

    Returns the figure and the rollout's kind, or ``None`` if the run has no rollout.
    """
    try:
        directory = RunDirectory.open(run.path, LearnerConfig.from_dict)
        records = directory.load_rollouts()
    except RunDirectoryError:
        return None
    if not records:
        return None
    config = directory.config
    system = get_system(config.system, **config.system_overrides)
    first = run.summary.rollouts_to_success
    record = records[first - 1] if first is not None and first <= len(records) else records[-1]
    outcome = "success" if first is not None else "no success"
    title = (
        f"{run.system}, {run.learner}, seed {run.summary.seed}: real rollout "
        f"{record.index + 1} of {len(records)} ({outcome})"
    )
    path = figures / f"{slug(run.system)}_{run.learner}_seed{run.summary.seed}.png"
    plots.iteration_figure(
        directory, system, record, coordinates=thesis_coordinates(system), path=path, title=title
    )
    return path, record.kind


def _curves(runs: list[RunData], length: int) -> np.ndarray:
    """``(seeds, length)`` realised costs; a run that stopped holds its last cost."""
    costs = np.full((len(runs), length), np.nan)
    for i, run in enumerate(runs):
        values = [m.realised_cost for m in run.metrics]
        if values:
            costs[i, : len(values)] = values
            costs[i, len(values) :] = values[-1]
    return costs


def learning_figure(system: str, by_learner: dict[str, list[RunData]], figures: Path) -> Path:
    """Every learner's realised cost per real rollout on ``system``: median and quartiles."""
    groups = {learner: runs for learner, runs in by_learner.items() if runs}
    length = max([len(r.metrics) for runs in groups.values() for r in runs] + [1])
    curves = {learner: _curves(runs, length) for learner, runs in groups.items()}
    return plots.learning_curves(
        figures / f"{slug(system)}_learning_curves.png", curves, f"{system}: learning curves"
    )
