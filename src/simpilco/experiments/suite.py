"""The benchmark suites: which systems, budgets and settings, and the thesis' numbers.

The ``thesis`` suite is the thesis' chapter 4: the pendulum with a spring at
100, 200 and 500 N/m (section 4.1) and the cart-pole with an elastic band at
25, 50 and 120 N/m (section 4.2), each learned by ``pilco``,
``difference`` and ``residual``. ``mismatch`` is the model-mismatch
suite: a pendulum and a cart-pole whose simplified models also have wrong
masses and lengths and no friction
(:data:`~simpilco.systems.registry.MODEL_ERRORS`). ``baselines`` is
PILCO's own pendulum and cart-pole (k = 0), learned by ``pilco``, to compare
with published PILCO results. ``user`` is systems written as a user writes
one (:mod:`simpilco.systems.examples`): a cart-pole rig with Coulomb
friction and an actuator delay against a frictionless model, and
Gymnasium's ``MountainCarContinuous-v0``, which ends the episode at its goal
and whose state has coordinates of very different scales. ``quick`` is a small
subset with tiny budgets that checks the whole pipeline in a few minutes; its
numbers mean nothing.

The thesis reports one run per case, in unnumbered tables titled by the
stiffness ("Number of iterations", "Total used time", for "Our Algorithm"
and "PILCO"); :data:`THESIS` holds them, with where each table is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from simpilco.errors import ConfigError

__all__ = [
    "SUITES",
    "THESIS",
    "Suite",
    "ThesisRow",
    "ThesisTable",
    "get_suite",
    "is_pendulum",
]


@dataclass(frozen=True)
class ThesisRow:
    """One learner's line of a thesis table.

    Attributes:
        iterations: "Number of iterations".
        seconds: "Total used time" (s), on the thesis' machine.
    """

    iterations: int
    seconds: float


@dataclass(frozen=True)
class ThesisTable:
    """A thesis table of chapter 4: its place in the thesis and its rows.

    Attributes:
        source: where the table is in the thesis.
        rows: learner (``difference`` is "Our Algorithm") -> its row.
    """

    source: str
    rows: dict[str, ThesisRow]


def _table(section: str, title: str, ours: tuple[int, float], pilco: tuple[int, float]):
    return ThesisTable(
        f'thesis section {section}, table "{title}"',
        {"difference": ThesisRow(*ours), "pilco": ThesisRow(*pilco)},
    )


THESIS: dict[str, ThesisTable] = {
    "pendulum-spring/k100": _table("4.1", "Stiffness 100 N/m", (2, 212), (6, 1306)),
    "pendulum-spring/k200": _table("4.1", "Stiffness 200 N/m", (3, 410), (4, 624)),
    "pendulum-spring/k500": _table("4.1", "Stiffness 500 N/m", (2, 602), (3, 821)),
    "cartpole-band/k25": _table("4.2", "Stiffness 25 N/m", (2, 218), (5, 996)),
    "cartpole-band/k50": _table("4.2", "Stiffness 50 N/m", (3, 405), (6, 1415)),
    "cartpole-band/k120": _table("4.2", "Stiffness 120 N/m", (15, 2328), (23, 6816)),
}
"""System name -> the thesis' table for it (chapter 4)."""


def is_pendulum(system: str) -> bool:
    """Whether a named system is a pendulum (else a cart-pole): it picks the rollout budget."""
    return system.startswith("pendulum")


@dataclass(frozen=True)
class Suite:
    """A set of benchmark configurations and their defaults.

    Attributes:
        name: the suite's name (``--suite``).
        systems: the configurations, each a named system.
        description: one line for the report.
        learners: learners run by default (any of
            :data:`~simpilco.learners.config.LEARNERS` can be asked for).
        seeds: seeds per configuration and learner by default.
        max_rollouts_pendulum: real-rollout budget of a pendulum run.
        max_rollouts_cartpole: real-rollout budget of a cart-pole run.
        wall_budget: per-run wall-clock budget (s); the run stops at the
            first iteration boundary past it. The default, 2 h, is above the
            longest time in the thesis' tables (PILCO, cart-pole k = 120: 6816 s).
        options: further :class:`~simpilco.learners.config.LearnerConfig`
            fields for every run of the suite.
    """

    name: str
    systems: tuple[str, ...]
    description: str
    learners: tuple[str, ...] = ("pilco", "difference", "residual")
    seeds: int = 5
    max_rollouts_pendulum: int = 15
    max_rollouts_cartpole: int = 25
    wall_budget: float = 7200.0
    options: dict[str, Any] = field(default_factory=dict)


UNTIL_SUCCESS: dict[str, Any] = {"confirm_rollouts": 0}
"""The option of the suites that compare rollouts and time to the first success with the
thesis' tables (a learning run's default confirms a success with one more rollout)."""

SUITES: dict[str, Suite] = {
    "thesis": Suite(
        "thesis",
        tuple(THESIS),
        "the thesis' chapter 4: every spring pendulum and band cart-pole, default settings, "
        "each run stopping at its first success",
        options=UNTIL_SUCCESS,
    ),
    "mismatch": Suite(
        "mismatch",
        ("pendulum-mismatch/k100", "cartpole-mismatch/k25"),
        "model mismatch: the thesis' k100 pendulum and k25 cart-pole, whose simplified models "
        "also have masses and lengths 25-30 % off and no friction, default settings, each run "
        "stopping at its first success",
        options=UNTIL_SUCCESS,
    ),
    "baselines": Suite(
        "baselines",
        ("pendulum", "cartpole"),
        "PILCO's pendulum and cart-pole swing-ups (k = 0), learned by pilco, for comparison "
        "with published PILCO results, each run stopping at its first success",
        learners=("pilco",),
        options=UNTIL_SUCCESS,
    ),
    "user": Suite(
        "user",
        ("mountain-car", "cartpole-rig"),
        "systems written as a user writes one: a cart-pole rig with Coulomb friction and an "
        "actuator delay against a frictionless model, and Gymnasium's MountainCarContinuous-v0 "
        "(ends the episode at its goal, unscaled state, wrong hill in the model), learned by "
        "residual, each run stopping at its first success",
        learners=("residual",),
        max_rollouts_pendulum=6,
        max_rollouts_cartpole=6,
        wall_budget=3600.0,
        options=UNTIL_SUCCESS,
    ),
    "quick": Suite(
        "quick",
        ("pendulum-spring/k100",),
        "pipeline check: one configuration, one seed, 3 rollouts, 30 policy iterations, "
        "one confirmation rollout after the first success",
        learners=("pilco", "difference"),
        seeds=1,
        max_rollouts_pendulum=3,
        max_rollouts_cartpole=3,
        wall_budget=600.0,
        options={"policy_iterations": 30, "confirm_rollouts": 1},
    ),
}
"""Suite name -> :class:`Suite`."""


def get_suite(name: str) -> Suite:
    """The suite called ``name``; an unknown name is a :class:`ConfigError`."""
    try:
        return SUITES[name]
    except KeyError:
        raise ConfigError(f"--suite must be one of {', '.join(SUITES)}, got {name!r}") from None
