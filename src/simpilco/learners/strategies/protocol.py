"""What a learner is: the three things the learning loop asks of it.

The loop (:mod:`simpilco.learners.loop`) records each real rollout, asks
the learner for a model of the data, trains that model's GP, asks the
learner to improve the policy on it, and runs the result. A learner
provides

* its **first policy** (:meth:`Learner.first_policy`): random controls for
  ``pilco``, CMA-ES on the simplified model for ``difference`` and
  ``residual``;
* its **model** of the real data (:meth:`Learner.learn_model`): where the GP
  lives (the state, the difference from a reference, the residual of the
  simplified model) and how the policy is evaluated on it;
* its **improvement step** (:meth:`Learner.improve`): L-BFGS on the model's
  expected cost, and for ``residual`` a replanned search.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from simpilco.engine import RBFParams
from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.learner_model import LearnerModel
from simpilco.learners.model_fit import FittedGP
from simpilco.learners.policy_search import SearchResult
from simpilco.runs import RolloutRecord
from simpilco.systems import LearningSystem

__all__ = ["FirstPolicy", "Improvement", "LearnedModel", "Learner"]


@dataclass(frozen=True)
class FirstPolicy:
    """Where a run starts.

    Attributes:
        params: the first policy search's start.
        runs_first: the initial rollouts run ``params`` (kind ``"initial"``);
            else they run random controls (kind ``"random"``).
        file: the run file ``params`` is stored in (``""`` when none).
        metrics: entries of the initial rollout's ``metrics.jsonl`` line.
        reference: ``(states (H+1, D), controls (H, F))`` of the first
            policy's simplified-model rollout, or ``None``.
    """

    params: RBFParams
    runs_first: bool = False
    file: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    reference: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class LearnedModel:
    """A learner's model of the real data, before its GP is trained.

    Attributes:
        model: gives the GP's training data and, with the trained GP, the engine's
            dynamics model the policy is evaluated on.
        system: the system whose simplified model it corrects (the system
            itself, or a :class:`~simpilco.learners.correction.CorrectedSystem`).
        arrays: arrays saved with the policy optimised on it.
        metrics: entries of the ``metrics.jsonl`` line.
    """

    model: LearnerModel
    system: LearningSystem
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Improvement:
    """The policy to run next and how it was found.

    Attributes:
        result: the chosen policy and its prediction.
        metrics: entries of the ``metrics.jsonl`` line.
        log: a line for the progress log, or ``None``.
        arrays: arrays written to the iteration's policy file beside the policy.
    """

    result: SearchResult
    metrics: dict[str, Any] = field(default_factory=dict)
    log: str | None = None
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


class Learner(Protocol):
    """A learning method, registered by name in :data:`simpilco.learners.strategies.LEARNERS`.

    Attributes:
        name: its name (``--learner``).
        first_stage: what it does before its first real rollout, in words.
    """

    name: str
    first_stage: str

    def models_the_reference(self, config: LearnerConfig) -> bool:
        """Whether its GP, configured by ``config``, models the real system's difference
        from the first policy's simplified-model trajectory (``reference.npz``), which is
        then the reference of every prediction."""
        ...

    def initial_rollouts(self, config: LearnerConfig) -> int:
        """Rollouts before the first model is learned."""
        ...

    def default_centres(self, system) -> int:
        """RBF centres of the policy when the configuration leaves them at 0."""
        ...

    def check(self, config: LearnerConfig, system: LearningSystem) -> None:
        """Raise :class:`~simpilco.errors.ConfigError` if ``config`` cannot run on
        ``system``; called before the run directory is created."""
        ...

    def first_policy(self, ctx: LearningContext) -> FirstPolicy:
        """The first policy (searched once, then read back from the run directory)."""
        ...

    def learn_model(
        self, ctx: LearningContext, first: FirstPolicy, records: Sequence[RolloutRecord]
    ) -> LearnedModel:
        """The model of the real rollouts ``records`` (those that did not fail), before the
        GP is trained on their :attr:`~simpilco.runs.RolloutRecord.trajectory`."""
        ...

    def improve(
        self,
        ctx: LearningContext,
        learned: LearnedModel,
        gp: FittedGP,
        start: RBFParams,
        index: int,
    ) -> Improvement:
        """A better policy than ``start`` on the learned model with its trained ``gp``."""
        ...
