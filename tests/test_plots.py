"""The figures of a run: what each line is called and how rollouts are numbered.

Users found the learning curve numbering rollouts from 1 (the files start at
``rollout_000``) with fractional ticks, and a ``residual`` run's figure
calling the first policy's simplified-model trajectory a "reference" on
rollouts of other policies (and so a ``difference`` run whose reference is
re-based on each policy).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from simpilco.learners import LearnerConfig  # noqa: E402
from simpilco.learners.plots import draw_learning_curve, draw_rollout  # noqa: E402
from simpilco.runs import RolloutRecord, RunDirectory  # noqa: E402
from simpilco.systems import get_system  # noqa: E402


def _metrics(n):
    return [
        {"rollout": i, "realised_cost": 30.0 - i, "success": i == n - 1, "predicted_J": 20.0}
        for i in range(n)
    ]


def test_the_learning_curve_numbers_rollouts_as_the_files_do_with_whole_ticks():
    fig = draw_learning_curve(_metrics(3))
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert all(float(t).is_integer() for t in ticks)
    assert [line.get_xdata().tolist() for line in ax.get_lines()[:1]] == [[0, 1, 2]]
    assert "rollout_NNN" in ax.get_xlabel()
    plt.close(fig)


def _labels(fig):
    return {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts}


def _run(path, learner, **options):
    """A run directory of ``learner`` on the pendulum with rollouts 0 and 1 (no learning)."""
    system = get_system("pendulum")
    config = LearnerConfig.build(learner, system="pendulum", seed=0, **options)
    run = RunDirectory.create(path, config, {"name": "pendulum", "config": {}})
    H, D, F = system.horizon, system.state_dim, system.control_dim
    states, controls = np.zeros((H + 1, D)), np.zeros((H, F))
    times = system.dt * np.arange(H + 1)
    first = "random" if learner == "pilco" else "initial"
    if learner != "pilco":
        run.save_arrays("reference.npz", {"states": states + 0.1, "controls": controls})
    prediction = {"predicted_means": states, "predicted_covs": np.zeros((H + 1, D, D))}
    run.save_arrays("policies/policy_001.npz", {**prediction, "predicted_costs": np.ones(H + 1)})
    for index, kind in enumerate([first, "policy"]):
        file = "policies/policy_001.npz" if kind == "policy" else ""
        run.save_rollout(RolloutRecord(index, states, controls, times, kind, file, False, index))
    return run, system


@pytest.mark.parametrize(
    ("learner", "options", "rollout", "drawn", "absent"),
    [
        ("difference", {}, 1, "reference of the difference model", None),
        ("difference", {"rebase_reference": True}, 0, "simplified model, this policy", None),
        ("difference", {"rebase_reference": True}, 1, None, "reference"),
        ("residual", {}, 0, "simplified model, this policy", None),
        ("residual", {}, 1, None, "reference"),
        ("pilco", {}, 1, None, "reference"),
    ],
)
def test_each_line_is_labelled_by_what_it_is(tmp_path, learner, options, rollout, drawn, absent):
    run, system = _run(tmp_path / "run", learner, **options)
    fig = draw_rollout(run, system, run.load_rollouts()[rollout])
    labels = _labels(fig)
    plt.close(fig)
    if drawn is not None:
        assert drawn in labels
    if absent is not None:
        assert not any(absent in label for label in labels), labels
