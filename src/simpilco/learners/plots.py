"""Figures of a run: real against predicted trajectories, and the learning curve.

Modelled on the thesis' Figures 4.2-4.8: each state coordinate over time
(real rollout against the predicted mean and its 2-sigma band), the
control signal, and the per-step cost.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from simpilco.learners.config import LearnerConfig
from simpilco.learners.recording import predicted_observation
from simpilco.learners.strategies import strategy
from simpilco.runs import RolloutRecord, RunDirectory
from simpilco.systems import System

__all__ = [
    "draw_learning_curve",
    "draw_rollout",
    "iteration_figure",
    "learning_curve",
    "learning_curves",
    "plot_run",
    "reference_label",
]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def reference_label(config: LearnerConfig, kind: str) -> str | None:
    """What ``reference.npz``'s trajectory is on a rollout of kind ``kind``, or ``None``
    where it has nothing to do with the policy that ran.

    It is the simplified-model rollout of the first (CMA-ES) policy from the
    mean initial state: for ``difference`` the reference its GP models the
    real system's difference from, on every rollout; for another learner (and
    ``difference`` with ``rebase_reference``) only the first policy's own
    prediction by the simplified model.
    """
    if strategy(config.learner).models_the_reference(config):
        return "reference of the difference model (simplified model, first policy)"
    if kind == "initial":
        return "simplified model, this policy (mean start)"
    return None


def iteration_figure(
    run: RunDirectory,
    system: System,
    record: RolloutRecord,
    *,
    coordinates: Sequence[int] | None = None,
    path: Path | None = None,
    title: str | None = None,
) -> Path:
    """Write the figure of one real rollout (:func:`draw_rollout`) and return its path.

    ``path`` defaults to ``figures/rollout_NNN.png`` of the run.
    """
    fig = draw_rollout(run, system, record, coordinates=coordinates, title=title)
    if path is None:
        path = run.path / "figures" / f"rollout_{record.index:03d}.png"
    fig.savefig(path, dpi=90)
    _pyplot().close(fig)
    return path


def draw_rollout(
    run: RunDirectory,
    system: System,
    record: RolloutRecord,
    *,
    coordinates: Sequence[int] | None = None,
    title: str | None = None,
):
    """The figure of one real rollout: each state coordinate against the prediction made
    for its policy (mean and 2-sigma band), the control, and the per-step cost.

    Args:
        run: the run directory.
        system: the run's system.
        record: the rollout.
        coordinates: state coordinates to draw, in this order (default all).
        title: the figure's title (default system, rollout, kind and outcome).
    """
    plt = _pyplot()
    prediction = run.load_arrays(record.policy_file) if record.kind == "policy" else None
    if prediction is not None:
        observed_means, observed_variances = predicted_observation(prediction)
    label = reference_label(run.config, record.kind)
    reference = run.load_arrays("reference.npz") if label is not None else None
    t = record.times
    coordinates = list(range(system.state_dim)) if coordinates is None else list(coordinates)
    D = len(coordinates)
    fig, axes = plt.subplots(D + 2, 1, figsize=(7, 1.9 * (D + 2)), sharex=True)
    for i, ax in zip(coordinates, axes[:D], strict=True):
        ax.plot(t, record.states[:, i], color="C0", lw=1.5, label="real (observed)")
        if prediction is not None:
            mean = observed_means[:, i]
            std = np.sqrt(np.maximum(observed_variances[:, i], 0.0))
            ax.plot(t, mean, color="C1", lw=1.2, label="predicted mean")
            ax.fill_between(
                t,
                mean - 2 * std,
                mean + 2 * std,
                color="C1",
                alpha=0.25,
                lw=0,
                label="predicted ±2σ",
            )
        if reference is not None:
            ax.plot(
                t,
                reference["states"][:, i],
                color="0.4",
                ls="--",
                lw=1.0,
                label=label,
            )
        ax.set_ylabel(system.state_names[i])
    axes[0].legend(fontsize=7, loc="best")
    ax = axes[D]
    ax.step(t[:-1], record.controls[:, 0], where="post", color="C2", lw=1.2, label="applied")
    if reference is not None:
        ax.step(
            t[:-1],
            reference["controls"][:, 0],
            where="post",
            color="0.4",
            ls="--",
            lw=1.0,
            label=label.split(" (")[0],
        )
    ax.set_ylabel(system.control_names[0])
    ax.legend(fontsize=7, loc="best")
    ax = axes[D + 1]
    ax.plot(t, system.cost_of(record.states), color="C0", label="real")
    if prediction is not None:
        ax.plot(t, prediction["predicted_costs"], color="C1", label="predicted E[c]")
    ax.set_ylabel("cost")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(f"time ({system.time_unit})")
    ax.legend(fontsize=7, loc="best")
    status = (
        "failed" if record.failed else ("success" if system.is_success(record.to_rollout()) else "")
    )
    if title is None:
        title = f"{system.name}: rollout {record.index} ({record.kind}) {status}"
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def learning_curve(path: Path, metrics: list[dict]) -> Path:
    """Write :func:`draw_learning_curve` to ``path`` and return it."""
    fig = draw_learning_curve(metrics)
    fig.savefig(path, dpi=90)
    _pyplot().close(fig)
    return path


def draw_learning_curve(metrics: list[dict]):
    """Realised cost of every real rollout and the predicted J of its policy, over the
    rollout's index (0-based, as ``rollouts/rollout_NNN.npz``)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    idx = [m["rollout"] for m in metrics]
    ax.plot(idx, [m["realised_cost"] for m in metrics], "o-", label="realised cost (real rollout)")
    pred = [(m["rollout"], m["predicted_J"]) for m in metrics if "predicted_J" in m]
    if pred:
        ax.plot(*zip(*pred, strict=True), "s--", label="predicted J")
    for m in metrics:
        if m["success"]:
            ax.axvline(m["rollout"], color="C2", alpha=0.3, lw=6)
    ax.set_xlabel("real rollout (rollout_NNN)")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("sum of per-step cost")
    ax.set_title("learning curve (green: success)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def learning_curves(path: Path, curves: dict[str, np.ndarray], title: str) -> Path:
    """Realised cost per real rollout over seeds: median line and interquartile band per learner.

    Args:
        path: the PNG to write.
        curves: learner -> ``(seeds, rollouts)`` realised costs (NaN where a
            seed has no such rollout).
        title: the figure's title.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for colour, (learner, costs) in enumerate(curves.items()):
        costs = np.atleast_2d(np.asarray(costs, dtype=float))
        x = np.arange(1, costs.shape[1] + 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
            low, median, high = np.nanpercentile(costs, [25, 50, 75], axis=0)
        label = f"{learner} (median of {costs.shape[0]} seed{'s' * (costs.shape[0] != 1)})"
        ax.plot(x, median, "o-", color=f"C{colour}", ms=3, label=label)
        ax.fill_between(x, low, high, color=f"C{colour}", alpha=0.2, lw=0)
    ax.set_xlabel("real rollout")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("realised cost (sum over steps)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_run(run: RunDirectory, system: System) -> list[Path]:
    """(Re)draw every figure of a run directory.

    Every file is read before the first figure is drawn, so a damaged one
    stops the redraw with a :class:`~simpilco.runs.RunDirectoryError` and
    leaves the figures as they were.
    """
    records = run.load_checked_rollouts()
    paths = [iteration_figure(run, system, r) for r in records]
    metrics = run.load_metrics()
    if metrics:
        paths.append(learning_curve(run.path / "figures" / "learning_curve.png", metrics))
    return paths
