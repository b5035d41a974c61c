"""The task: what is asked of a system, apart from its dynamics.

A :class:`Task` fixes the initial-state distribution
``x_0 ~ N(init_mean, init_cov)`` (diagonal), the horizon ``H`` of control
periods ``dt``, the control limit ``|u_i| <= u_max``, the saturating cost
``c(x) = 1 - exp(-|M z - p*|^2 / (2 w^2))`` on the augmented state
``z = [x, sin(x_a), cos(x_a)]`` (:class:`~simpilco.systems.spec.CostSpec`),
the success test of a rollout and the bounds ``|x_i| <= state_limits_i``
beyond which a trajectory has run away.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec, SuccessSpec

__all__ = ["SuccessTest", "Task"]

SuccessTest = SuccessSpec | Callable[[Rollout], bool]
"""A :class:`SuccessSpec` (judged with the task's cost and ``dt``) or any ``Rollout -> bool``."""


def _readonly(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ConfigError(f"Task.{name} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Task:
    """What a learner must achieve; the arrays are stored as read-only float copies.

    Attributes:
        state_names: D labels of the state coordinates, with units.
        control_names: F labels of the controls, with units.
        angle_indices: state coordinates that are angles.
        dt: control period (s).
        horizon: control periods per rollout H.
        u_max: controls are clipped to ``[-u_max, u_max]``.
        init_mean: (D,) mean of the initial state.
        init_cov: (D, D) diagonal covariance of the initial state.
        cost: the saturating cost.
        success: the success test (:data:`SuccessTest`).
        state_limits: (D,) bound on ``|x_i|`` (``inf``: unbounded).
        goal_state: (D,) equilibrium of the simplified model at the cost's
            target, or ``None`` where it is not known.
        time_unit: the unit of ``dt`` and of every time shown (``"s"``; a
            system stepped by an environment may count ``"steps"``).
    """

    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    angle_indices: tuple[int, ...]
    dt: float
    horizon: int
    u_max: float
    init_mean: np.ndarray
    init_cov: np.ndarray
    cost: CostSpec
    success: SuccessTest
    state_limits: np.ndarray
    goal_state: np.ndarray | None = None
    time_unit: str = "s"

    def __post_init__(self) -> None:
        D = len(self.state_names)
        object.__setattr__(self, "init_mean", _readonly(self.init_mean, (D,), "init_mean"))
        object.__setattr__(self, "init_cov", _readonly(self.init_cov, (D, D), "init_cov"))
        object.__setattr__(self, "state_limits", _readonly(self.state_limits, (D,), "state_limits"))
        if self.goal_state is not None:
            object.__setattr__(self, "goal_state", _readonly(self.goal_state, (D,), "goal_state"))

    @property
    def state_dim(self) -> int:
        """D, the number of state coordinates."""
        return len(self.state_names)

    @property
    def control_dim(self) -> int:
        """F, the number of controls."""
        return len(self.control_names)

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, D)`` draws ``init_mean + sigma * e``, ``sigma = sqrt(diag(init_cov))``,
        ``e ~ N(0, I)`` from ``rng``."""
        std = np.sqrt(np.diag(self.init_cov))
        return self.init_mean + std * rng.standard_normal((n, self.state_dim))

    def tip(self, states) -> np.ndarray:
        """The cost's "tip" ``M z`` (N, P) of states (N, D)."""
        return self.cost.tip(np.asarray(states, dtype=float))

    def cost_of(self, states) -> np.ndarray:
        """Per-state saturating cost (N,) of states (N, D)."""
        return self.cost.cost(np.asarray(states, dtype=float))

    def is_success(self, rollout: Rollout) -> bool:
        """The success test on the observed states of ``rollout``."""
        if isinstance(self.success, SuccessSpec):
            return self.success.holds(rollout, self.cost, self.dt)
        return bool(self.success(rollout))

    def in_bounds(self, states) -> bool:
        """False when any state is non-finite or some ``|x_i| > state_limits_i``."""
        s = np.asarray(states, dtype=float)
        return bool(np.all(np.isfinite(s)) and np.all(np.abs(s) <= self.state_limits))
