"""What a learner's model of the real data is to the rest of the learners.

Two implement it: :class:`~simpilco.learners.frame.ModelFrame` (a GP on the
real state, or on its difference from a reference trajectory: ``pilco``,
``difference``) and :class:`~simpilco.learners.residual.ResidualFrame` (a GP
on the residual of the simplified model: ``residual``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from simpilco.engine import DynamicsModel, Gaussian
from simpilco.engine.kernel import GPPosterior

__all__ = ["LearnerModel"]


class LearnerModel(Protocol):
    """The GP's training data from real rollouts, and the engine's model once it is trained.

    Attributes:
        init: the Gaussian the engine's model is propagated from.
    """

    init: Gaussian

    def training_data(
        self, trajectories: Sequence[tuple[np.ndarray, np.ndarray]], angles: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """GP inputs and targets from ``(states (H+1, D), controls (H, F))`` pairs."""
        ...

    def dynamics(self, gp: GPPosterior | None, angles: Sequence[int]) -> DynamicsModel:
        """The model with the trained GP ``gp``, for :func:`~simpilco.engine.evaluate_policy`."""
        ...
