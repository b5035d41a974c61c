"""Declared interfaces of a system: the real system, the simplified model, what learners read.

A learning problem has three parts:

* the **real system**, reachable only through one call, ``rollout(policy,
  seed) -> Rollout`` (:class:`RealSystem`): a hardware driver, a Gymnasium
  environment or the built-in simulator answers it;
* the **simplified model**, a pure JAX one-period map
  ``x_{t+1} = f(x_t, u_t)`` (:class:`SimplifiedModel`), with a channel
  ``f(x, u + force(x, u))`` for a force added where the control acts;
* the **task**: initial distribution, horizon, control limit, cost and
  success test (:class:`~simpilco.systems.task.Task`).

:class:`LearningSystem` declares exactly what the learners read of a system
assembled from the three; :class:`~simpilco.systems.System` (the thesis'
systems) and :class:`~simpilco.systems.UserSystem` (yours, possibly with a
Gymnasium environment as its real system) both satisfy it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar, Protocol, runtime_checkable

import jax
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.systems.integrate import Force
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec

__all__ = [
    "CalibratableSystem",
    "DataclassRecord",
    "LearningSystem",
    "Policy",
    "RealSystem",
    "SimplifiedModel",
]

Policy = Callable[[np.ndarray], Any]
"""``policy(observed state (D,)) -> control (F,)`` or a scalar, plain NumPy."""


@runtime_checkable
class RealSystem(Protocol):
    """The real system: one run of ``policy`` is the only way to learn about it."""

    def rollout(self, policy: Policy, seed: int, x0: np.ndarray | None = None) -> Rollout:
        """Run ``policy`` for one episode of the task's horizon.

        ``seed`` makes the run repeatable where the real system allows it
        (initial state, measurement noise); ``x0`` asks for a given true
        initial state where the real system can be put there.
        """
        ...


@runtime_checkable
class SimplifiedModel(Protocol):
    """A pure JAX model of one control period (jit-, vmap- and grad-able)."""

    def step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """``x_{t+1} = f(x_t, clip(u_t, ±u_max))`` for ``x`` (D,) and ``u`` (F,) or scalar."""
        ...

    def step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """:meth:`step` with ``force(x, u)`` (F,) added to the clipped control."""
        ...


@runtime_checkable
class DataclassRecord(Protocol):
    """A dataclass instance (``dataclasses.asdict`` writes it to a run's ``config.json``)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]


@runtime_checkable
class LearningSystem(Protocol):
    """Everything a learner reads of a system (and nothing else).

    Shapes: ``D`` states, ``F`` controls, ``A = len(angle_indices)`` angles.
    """

    @property
    def name(self) -> str:
        """Shown in logs and plots, recorded in ``config.json``."""
        ...

    @property
    def config(self) -> DataclassRecord:
        """The JSON-able description recorded in ``config.json``."""
        ...

    @property
    def model_error(self) -> tuple[tuple[str, float], ...]:
        """``(parameter, wrong value)`` pairs of the simplified model; ``()``: none known."""
        ...

    @property
    def state_dim(self) -> int:
        """D."""
        ...

    @property
    def control_dim(self) -> int:
        """F."""
        ...

    @property
    def state_names(self) -> tuple[str, ...]:
        """D labels, with units."""
        ...

    @property
    def control_names(self) -> tuple[str, ...]:
        """F labels, with units."""
        ...

    @property
    def angle_indices(self) -> tuple[int, ...]:
        """State coordinates that are angles (augmented with their sine and cosine)."""
        ...

    @property
    def dt(self) -> float:
        """Control period (s)."""
        ...

    @property
    def time_unit(self) -> str:
        """The unit of ``dt`` and of the times shown (``"s"``)."""
        ...

    @property
    def horizon(self) -> int:
        """Control periods per rollout H."""
        ...

    @property
    def u_max(self) -> float:
        """Controls lie in ``[-u_max, u_max]``."""
        ...

    @property
    def init_mean(self) -> np.ndarray:
        """(D,) mean of the initial state."""
        ...

    @property
    def init_cov(self) -> np.ndarray:
        """(D, D) diagonal covariance of the initial state."""
        ...

    @property
    def goal_state(self) -> np.ndarray | None:
        """(D,) equilibrium of the simplified model at the cost's target, or ``None``."""
        ...

    @property
    def cost(self) -> CostSpec:
        """The saturating cost."""
        ...

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, D) draws from ``N(init_mean, init_cov)``."""
        ...

    def cost_of(self, states: Any) -> np.ndarray:
        """(N,) per-state cost of states (N, D)."""
        ...

    def is_success(self, rollout: Rollout) -> bool:
        """The success test on a rollout's observed states."""
        ...

    def in_bounds(self, states: Any) -> bool:
        """False when any state is non-finite or beyond the state limits."""
        ...

    def simplified_step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """:meth:`SimplifiedModel.step`."""
        ...

    def simplified_step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """:meth:`SimplifiedModel.step_forced`."""
        ...

    def simplified_trajectory(self, x0: jax.Array, controls: jax.Array) -> jax.Array:
        """(H+1, D) states of the simplified model from ``x0`` under ``controls`` (H, F)."""
        ...

    def real_rollout(self, policy: Policy, seed: int, x0: np.ndarray | None = None) -> Rollout:
        """:meth:`RealSystem.rollout` of the system's real system."""
        ...


@runtime_checkable
class CalibratableSystem(LearningSystem, Protocol):
    """A system whose simplified model has named physical scales that may be refitted
    (:class:`~simpilco.systems.System`; a user system has none)."""

    @property
    def scale_parameters(self) -> tuple[str, ...]:
        """Names of the simplified model's positive physical scales (masses, lengths)."""
        ...

    @property
    def scale_values(self) -> tuple[float, ...]:
        """The simplified model's value of each of :attr:`scale_parameters`."""
        ...

    def rescaled_model(self, log_scales: jax.Array) -> SimplifiedModel:
        """The simplified model with scale ``i`` multiplied by ``exp(log_scales[i])``."""
        ...
