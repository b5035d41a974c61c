"""What every step of a learning run reads: the run, its configuration, the system, the policy.

Each random choice of a run is seeded from ``(seed, rollout index, purpose)``
(:meth:`LearningContext.seed`), so a resumed run continues exactly as an
uninterrupted one would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost
from simpilco.learners.config import LearnerConfig
from simpilco.learners.initial_policy import unravel_flat
from simpilco.learners.progress import Reporter
from simpilco.runs import RunDirectory
from simpilco.systems import LearningSystem

__all__ = ["CMA_PROGRESS", "LBFGS_PROGRESS", "LearningContext", "PURPOSES", "derived_seed"]

PURPOSES = {
    "rollout": 1,
    "random-controls": 2,
    "policy-init": 3,
    "gp": 4,
    "lbfgs": 5,
    "cma": 6,
    "refine": 7,
    "sampled": 8,
}
"""The random choices of a run, each with its own stream."""

LBFGS_PROGRESS = "iteration {}, J = {:.3f}"
CMA_PROGRESS = "generation {}, best cost {:.3f}"


def derived_seed(seed: int, index: int, purpose: str) -> int:
    """The seed of one random choice: a ``SeedSequence`` of ``(seed, index, purpose)``."""
    return int(np.random.SeedSequence([seed, index, PURPOSES[purpose]]).generate_state(1)[0])


@dataclass(frozen=True)
class LearningContext:
    """The fixed parts of a learning run.

    Attributes:
        run: the run directory.
        config: the run's configuration.
        system: the system learned (real system by rollouts, simplified model in JAX).
        reporter: where progress goes.
        policy: the RBF policy's static description.
        cost: the saturating cost of the system's task.
    """

    run: RunDirectory
    config: LearnerConfig
    system: LearningSystem
    reporter: Reporter
    policy: RBFPolicy
    cost: SaturatingCost

    @property
    def angles(self) -> tuple[int, ...]:
        """State coordinates that are angles."""
        return tuple(self.system.angle_indices)

    def params_from_vector(self, flat) -> RBFParams:
        """The policy's parameters from a flat vector (the ``ravel_pytree`` layout that
        CMA-ES searches and ``reference.npz`` stores)."""
        return unravel_flat(self.policy)(jnp.asarray(flat))

    def seed(self, index: int, purpose: str) -> int:
        """:func:`derived_seed` of this run's seed."""
        return derived_seed(self.config.seed, index, purpose)

    def progress(self, template: str = LBFGS_PROGRESS) -> Callable[[int, float], None]:
        """An optimiser callback ``(iteration, value)`` showing ``template.format(it, value)``."""
        return lambda it, value: self.reporter.update(template.format(it, value))
