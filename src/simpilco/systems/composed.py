"""A system assembled from a task, a simplified model and a real system.

:class:`ComposedSystem` writes the :class:`~simpilco.systems.protocols.LearningSystem`
interface once, by delegation: the task's numbers and tests come from
``self.task`` (:class:`~simpilco.systems.task.Task`), the simplified model's
steps from ``self.model`` (a :class:`~simpilco.systems.protocols.SimplifiedModel`)
and rollouts from ``self.real`` (a :class:`~simpilco.systems.protocols.RealSystem`).
:class:`~simpilco.systems.System` and :class:`~simpilco.systems.UserSystem`
derive from it and only build those three parts.
"""

from __future__ import annotations

import jax
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.systems.integrate import Force, open_loop_trajectory
from simpilco.systems.protocols import Policy, RealSystem, SimplifiedModel
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec
from simpilco.systems.task import SuccessTest, Task

__all__ = ["ComposedSystem"]


class ComposedSystem:
    """The learning interface of ``task``, ``model`` and ``real`` (set by the subclass)."""

    task: Task
    model: SimplifiedModel
    real: RealSystem

    # ---- the task ---------------------------------------------------------------
    @property
    def state_dim(self) -> int:
        """D, the number of state coordinates."""
        return self.task.state_dim

    @property
    def control_dim(self) -> int:
        """F, the number of controls."""
        return self.task.control_dim

    @property
    def state_names(self) -> tuple[str, ...]:
        """Labels of the state coordinates, with units."""
        return self.task.state_names

    @property
    def control_names(self) -> tuple[str, ...]:
        """Labels of the controls, with units."""
        return self.task.control_names

    @property
    def angle_indices(self) -> tuple[int, ...]:
        """State coordinates that are angles (augmented with sin and cos)."""
        return self.task.angle_indices

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.task.dt

    @property
    def time_unit(self) -> str:
        """The unit of ``dt`` and of the times shown (``"s"`` unless the task says otherwise)."""
        return self.task.time_unit

    @property
    def horizon(self) -> int:
        """Control periods per rollout H."""
        return self.task.horizon

    @property
    def u_max(self) -> float:
        """Controls are clipped to ``[-u_max, u_max]``."""
        return self.task.u_max

    @property
    def init_mean(self) -> np.ndarray:
        """(D,) mean of the initial state (read-only)."""
        return self.task.init_mean

    @property
    def init_cov(self) -> np.ndarray:
        """(D, D) diagonal covariance of the initial state (read-only)."""
        return self.task.init_cov

    @property
    def goal_state(self) -> np.ndarray | None:
        """(D,) equilibrium at the cost's target, or ``None`` where not known."""
        return self.task.goal_state

    @property
    def state_limits(self) -> np.ndarray:
        """(D,) bound on ``|x_i|`` beyond which a state is out of bounds (read-only)."""
        return self.task.state_limits

    @property
    def cost(self) -> CostSpec:
        """The saturating cost."""
        return self.task.cost

    @property
    def success(self) -> SuccessTest:
        """The success test of :meth:`is_success`."""
        return self.task.success

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, D)`` independent draws from ``N(init_mean, init_cov)``."""
        return self.task.sample_initial_states(rng, n)

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """One draw from ``N(init_mean, init_cov)`` (the first of a batch)."""
        return self.task.sample_initial_states(rng, 1)[0]

    def tip(self, states) -> np.ndarray:
        """The cost's "tip" (N, P) of states (N, D)."""
        return self.task.tip(states)

    def cost_of(self, states) -> np.ndarray:
        """Per-state saturating cost (N,) of states (N, D)."""
        return self.task.cost_of(states)

    def is_success(self, rollout: Rollout) -> bool:
        """The success test, judged on the observed states."""
        return self.task.is_success(rollout)

    def in_bounds(self, states) -> bool:
        """False when any state is non-finite or beyond :attr:`state_limits`."""
        return self.task.in_bounds(states)

    # ---- the simplified model ----------------------------------------------------
    def simplified_step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """One control period of the simplified model (pure JAX), ``u`` clipped to ``±u_max``."""
        return self.model.step(x, u)

    def simplified_step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """:meth:`simplified_step` with ``force(x, u)`` (F,) added to the clipped control
        (the channel of the residual learner's fitted correction)."""
        return self.model.step_forced(x, u, force)

    def simplified_trajectory(self, x0: jax.Array, controls: jax.Array) -> jax.Array:
        """States (H+1, D) of the simplified model from ``x0`` under ``controls`` (H, F)."""
        return open_loop_trajectory(self.simplified_step, x0, controls)

    # ---- the real system --------------------------------------------------------------
    def real_rollout(self, policy: Policy, seed: int, x0: np.ndarray | None = None) -> Rollout:
        """Run ``policy`` on the real system (:meth:`RealSystem.rollout`)."""
        return self.real.rollout(policy, seed, x0)
