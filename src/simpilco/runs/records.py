"""Typed records of what a run directory holds: a rollout, a metrics line, the summary.

A :class:`MetricsLine` is one line of ``metrics.jsonl`` and a
:class:`RunSummary` is ``summary.json``; ``from_json(to_json(r)) == r`` and
``to_json(from_json(d)) == d`` for every line and summary the learners write,
key order included.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simpilco.systems import Rollout

__all__ = ["MetricsLine", "RolloutRecord", "RunSummary"]


@dataclass(frozen=True)
class RolloutRecord:
    """A real rollout as recorded.

    Attributes:
        index: position in the run (0-based).
        states: ``(H + 1, D)`` observed states.
        controls: ``(H, F)`` applied controls.
        times: ``(H + 1,)`` times (s).
        kind: ``"random"`` (random controls), ``"initial"`` (the CMA-ES policy)
            or ``"policy"`` (an optimised policy).
        policy_file: name of the policy file that produced it ("" for random).
        failed: the rollout left its physical bounds or is not finite; it is
            kept on disk but not used for training.
        seed: the seed the real system was run with.
    """

    index: int
    states: np.ndarray
    controls: np.ndarray
    times: np.ndarray
    kind: str
    policy_file: str
    failed: bool
    seed: int

    @property
    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """``(states, controls)``: the pair a model is trained on."""
        return self.states, self.controls

    def to_rollout(self) -> Rollout:
        """The observed data as a :class:`simpilco.systems.Rollout` (for the success test)."""
        return Rollout(self.states, self.controls, self.times)


_LEADING = (
    "rollout",
    "iteration",
    "kind",
    "seed",
    "failed",
    "success",
    "realised_cost",
    "interaction_seconds",
)
_SECONDS = ("seconds_gp", "seconds_policy", "seconds_other")
_COMMON = frozenset((*_LEADING, *_SECONDS, "predicted_J"))


@dataclass(frozen=True)
class MetricsLine:
    """One line of ``metrics.jsonl``: one real rollout and the iteration that led to it.

    Attributes:
        rollout: the rollout's index (0-based).
        iteration: learning iteration (0 for the initial rollouts).
        kind: the rollout's kind (see :class:`RolloutRecord`).
        seed: the seed the real system was run with.
        failed: the rollout left its physical bounds or is not finite.
        success: the rollout solved the task.
        realised_cost: :math:`\\sum_{t=1}^{H} c(x_t)` of the observed states.
        interaction_seconds: :math:`t_H - t_0`, the real system's time.
        seconds_gp, seconds_policy, seconds_other: wall time of the GP
            training, the policy search and the rest of the iteration (s).
        predicted_cost: ``predicted_J``, the expected cost
            :math:`J(\\theta) = \\sum_t \\mathbb{E}[c(x_t)]` predicted for
            the optimised policy (``None`` but for ``policy`` rollouts).
        details: the learner's further fields (optimiser, GP, ...), as written.
        key_order: the order of the keys in the line read (``()`` for a new
            line: the fields above in order, ``details`` before the seconds).
    """

    rollout: int
    iteration: int
    kind: str
    seed: int
    failed: bool
    success: bool
    realised_cost: float
    interaction_seconds: float
    seconds_gp: float
    seconds_policy: float
    seconds_other: float
    predicted_cost: float | None = None
    details: Mapping[str, Any] = field(default_factory=dict)
    key_order: tuple[str, ...] = field(default=(), compare=False)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> MetricsLine:
        """The line ``data`` (a parsed JSON object); a missing field is a ``KeyError``."""
        return cls(
            rollout=data["rollout"],
            iteration=data["iteration"],
            kind=data["kind"],
            seed=data["seed"],
            failed=data["failed"],
            success=data["success"],
            realised_cost=data["realised_cost"],
            interaction_seconds=data["interaction_seconds"],
            seconds_gp=data["seconds_gp"],
            seconds_policy=data["seconds_policy"],
            seconds_other=data["seconds_other"],
            predicted_cost=data.get("predicted_J"),
            details={k: v for k, v in data.items() if k not in _COMMON},
            key_order=tuple(data),
        )

    def to_json(self) -> dict[str, Any]:
        """The line as a JSON object, its keys in :attr:`key_order`."""
        values: dict[str, Any] = {
            "rollout": self.rollout,
            "iteration": self.iteration,
            "kind": self.kind,
            "seed": self.seed,
            "failed": self.failed,
            "success": self.success,
            "realised_cost": self.realised_cost,
            "interaction_seconds": self.interaction_seconds,
        }
        if self.predicted_cost is not None:
            values["predicted_J"] = self.predicted_cost
        values.update(self.details)
        values.update(
            seconds_gp=self.seconds_gp,
            seconds_policy=self.seconds_policy,
            seconds_other=self.seconds_other,
        )
        order = [k for k in self.key_order if k in values]
        order += [k for k in values if k not in order]
        return {k: values[k] for k in order}


@dataclass(frozen=True)
class RunSummary:
    """``summary.json``: the run's outcome and where its time went (rewritten after
    every rollout).

    Attributes:
        learner, system, seed: what was run.
        success: some rollout solved the task.
        rollouts_to_success: real rollouts up to and including the first
            success (``None`` without one).
        learning_iterations: ``rollouts_to_success`` less the initial rollouts.
        rollouts: real rollouts so far.
        successes: rollouts that solved the task.
        failed_rollouts: rollouts that left their physical bounds.
        interaction_seconds: real-system time over all rollouts (s).
        wall_seconds: ``gp_seconds + policy_seconds + other_seconds``.
        gp_seconds, policy_seconds, other_seconds: sums of the metrics lines'.
        final_cost: the last rollout's realised cost (``None`` before one).
        max_rollouts: the rollout budget.
        horizon: steps per rollout, :math:`H`.
        dt: the time step (s).
        state: where the run stands: ``"running"``, ``"finished"`` (a success and
            its confirmations), ``"budget"`` (the rollout budget spent first),
            ``"stopped"`` (by its caller, between rollouts) or ``"interrupted"``
            (Ctrl-C or an error); ``None`` in a summary written before 0.2.0.
        time_unit: the unit of ``dt`` and of ``interaction_seconds`` (``"s"``
            unless the system counts time otherwise).
    """

    learner: str
    system: str
    seed: int
    success: bool
    rollouts_to_success: int | None
    learning_iterations: int | None
    rollouts: int
    successes: int
    failed_rollouts: int
    interaction_seconds: float
    wall_seconds: float
    gp_seconds: float
    policy_seconds: float
    other_seconds: float
    final_cost: float | None
    max_rollouts: int
    horizon: int
    dt: float
    state: str | None = None
    time_unit: str = "s"

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RunSummary:
        """The summary ``data`` (a parsed JSON object); a missing field is a ``KeyError``
        (``state`` and ``time_unit``, which 0.1.0 did not write, may be missing)."""
        later = {"state": None, "time_unit": "s"}
        fields = [f.name for f in dataclasses.fields(cls) if f.name not in later]
        return cls(
            **{name: data[name] for name in fields},
            **{name: data.get(name, default) for name, default in later.items()},
        )

    def to_json(self) -> dict[str, Any]:
        """The summary as a JSON object, in the order of the fields."""
        return dataclasses.asdict(self)
