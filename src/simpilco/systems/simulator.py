"""The built-in real system: the full physics, integrated, observed with noise.

One rollout of ``policy`` from a seed ``s``: a generator
``numpy.random.default_rng(s)`` draws the true initial state
``x_0 ~ N(init_mean, init_cov)`` (unless ``x0`` is given) and then, at each
period, the measurement noise; the policy sees
``y_t = x_t + N(0, noise_std^2 I)``, its control is clipped to ``±u_max`` and
held, and ``x_{t+1}`` is ``substeps`` RK4 steps of the real derivative (the
spring or band included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems.integrate import Derivative, jit_rk4_hold_step
from simpilco.systems.protocols import Policy
from simpilco.systems.rollout import Rollout
from simpilco.systems.task import Task

__all__ = ["Simulator"]


@dataclass(frozen=True, eq=False)
class Simulator:
    """A simulated real system (answers :class:`~simpilco.systems.protocols.RealSystem`).

    Attributes:
        derivative: the real ``(x, u, params) -> dx/dt`` in JAX.
        params: its parameter pytree, leaves as JAX scalars (traced, so a new
            stiffness does not recompile the step).
        task: dt, horizon, control limit and initial distribution.
        substeps: RK4 steps per control period.
        noise_std: standard deviation of the measurement noise.
    """

    derivative: Derivative
    params: Any
    task: Task
    substeps: int
    noise_std: float

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """True next state from ``x`` (D,) under ``clip(u, ±u_max)`` (F,)."""
        out = jit_rk4_hold_step(
            self.derivative,
            x,
            u,
            self.params,
            self.task.dt,
            self.task.u_max,
            substeps=self.substeps,
        )
        return np.asarray(out)

    def _control(self, policy: Policy, obs: np.ndarray, t: int) -> np.ndarray:
        F, u_max = self.task.control_dim, self.task.u_max
        u = np.asarray(policy(obs.copy()), dtype=float).reshape(-1)
        if u.size != F:
            raise ConfigError(f"policy must return {F} control value(s), got shape {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ConfigError(f"policy returned a non-finite control {u} at step {t}")
        return np.clip(u, -u_max, u_max)

    def rollout(self, policy: Policy, seed: int, x0: np.ndarray | None = None) -> Rollout:
        """Run ``policy`` for ``horizon`` control periods (see the module docstring).

        Args:
            policy: observed state (D,) -> control (F,) or scalar, called once
                per period.
            seed: seeds the generator of the initial state and the noise.
            x0: true initial state (D,); default a draw from the task's distribution.

        Returns:
            the observed states, applied controls and times ``0, dt, ..., H dt``.
        """
        task = self.task
        rng = np.random.default_rng(seed)
        D, H = task.state_dim, task.horizon
        x = task.sample_initial_states(rng, 1)[0] if x0 is None else np.array(x0, dtype=float)
        if x.shape != (D,):
            raise ConfigError(f"x0 must have shape ({D},), got {x.shape}")
        states = np.empty((H + 1, D))
        controls = np.empty((H, task.control_dim))
        for t in range(H + 1):
            states[t] = x + self.noise_std * rng.standard_normal(D)
            if t == H:
                break
            controls[t] = self._control(policy, states[t], t)
            x = self.step(x, controls[t])
        return Rollout(states, controls, task.dt * np.arange(H + 1))
