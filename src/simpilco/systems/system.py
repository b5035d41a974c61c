"""A named system: its real version (rollouts only) and its simplified model.

The *real* system is reachable only through :meth:`System.real_rollout`, the
call a hardware driver would answer: a policy goes in, observed states and
applied controls come out. The *simplified* model is the same system with the
stiffness ``k`` set to 0 (no spring, no band) and, for a system with a model
error (:attr:`System.model_error`, the ``*-mismatch`` configurations), some
physical parameters replaced by wrong values; every other parameter is equal.
It is given in closed form as the pure JAX function :meth:`System.simplified_step`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import jax
import jax.numpy as jnp
import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems.cartpole import CARTPOLE, CartPoleBandConfig
from simpilco.systems.integrate import (
    Force,
    jit_rk4_hold_step,
    no_force,
    open_loop_trajectory,
    rk4_hold_step,
)
from simpilco.systems.pendulum import PENDULUM, PendulumSpringConfig
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec, Physics, SuccessSpec

__all__ = ["Config", "System"]

Config = PendulumSpringConfig | CartPoleBandConfig
_PHYSICS: dict[type, Physics] = {PendulumSpringConfig: PENDULUM, CartPoleBandConfig: CARTPOLE}


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class System:
    """A system with its configuration; see the module docstring.

    Attributes:
        name: the named configuration it came from (overrides appended).
        config: a :class:`PendulumSpringConfig` or :class:`CartPoleBandConfig`.
        model_error: ``(field, value)`` pairs: physical parameters (a field of
            the config's ``PHYSICAL_FIELDS``) that the simplified model has
            wrong, e.g. ``(("m", 0.75), ("b", 0.0))``; empty: only ``k`` differs.
    """

    name: str
    config: Config
    model_error: tuple[tuple[str, float], ...] = ()
    physics: Physics = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        physics = _PHYSICS.get(type(self.config))
        if physics is None:
            raise ConfigError(f"config must be one of {sorted(c.__name__ for c in _PHYSICS)}")
        object.__setattr__(self, "physics", physics)
        allowed = type(self.config).PHYSICAL_FIELDS
        for name, _ in self.model_error:
            if name not in allowed:
                raise ConfigError(
                    f"model_error names {name!r}; the simplified model's wrong parameters "
                    f"must be among {', '.join(allowed)}"
                )
        self.simplified_config  # noqa: B018  (validates the wrong values now)

    # ---- shapes and names -------------------------------------------------
    @property
    def state_dim(self) -> int:
        """D, the number of state coordinates."""
        return len(self.physics.state_names)

    @property
    def control_dim(self) -> int:
        """F, the number of control inputs."""
        return len(self.physics.control_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Labels of the state coordinates, with units."""
        return self.physics.state_names

    @property
    def control_names(self) -> tuple[str, ...]:
        """Labels of the controls, with units."""
        return self.physics.control_names

    @property
    def angle_indices(self) -> tuple[int, ...]:
        """State coordinates that are angles (augmented with sin and cos)."""
        return self.physics.angle_indices

    # ---- timing, limits, initial state --------------------------------------
    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.config.dt

    @property
    def horizon(self) -> int:
        """Control periods per rollout, ``round(duration / dt)``."""
        return round(self.config.duration / self.config.dt)

    @property
    def u_max(self) -> float:
        """Controls are clipped to ``[-u_max, u_max]``."""
        return self.config.u_max

    @cached_property
    def init_mean(self) -> np.ndarray:
        """(D,) mean of the initial state."""
        return _readonly(np.array(self.config.init_mean, dtype=float))

    @cached_property
    def init_cov(self) -> np.ndarray:
        """(D, D) diagonal covariance of the initial state, ``diag(init_std^2)``."""
        std = np.broadcast_to(np.asarray(self.config.init_std, dtype=float), (self.state_dim,))
        return _readonly(np.diag(std**2))

    @property
    def state_limits(self) -> np.ndarray:
        """(D,) generous bound on ``|x_i|`` beyond which a state is out of bounds."""
        return np.array(self.physics.state_limits, dtype=float)

    @cached_property
    def goal_state(self) -> np.ndarray:
        """(D,) the upright equilibrium whose tip is the cost's target: angles pi, rest 0."""
        goal = np.zeros(self.state_dim)
        goal[list(self.angle_indices)] = np.pi
        return _readonly(goal)

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, D)`` independent draws from ``N(init_mean, init_cov)`` (diagonal)."""
        std = np.sqrt(np.diag(self.init_cov))
        return self.init_mean + std * rng.standard_normal((n, self.state_dim))

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """One draw from ``N(init_mean, init_cov)``."""
        return self.sample_initial_states(rng, 1)[0]

    # ---- cost and success ----------------------------------------------------
    @cached_property
    def cost(self) -> CostSpec:
        """The saturating tip cost (:class:`CostSpec`)."""
        return self.physics.cost(self.config)

    @property
    def success(self) -> SuccessSpec:
        """Thresholds of :meth:`is_success`."""
        return self.physics.success

    @property
    def success_radius(self) -> float:
        """Tip distance (m) from the target allowed over the last second: 0.1 m."""
        return self.physics.success.radius

    def tip(self, states) -> np.ndarray:
        """Tip positions (N, 2) of states (N, D)."""
        return self.cost.tip(np.asarray(states, dtype=float))

    def cost_of(self, states) -> np.ndarray:
        """Per-state saturating cost (N,) of states (N, D)."""
        return self.cost.cost(np.asarray(states, dtype=float))

    def is_success(self, rollout: Rollout) -> bool:
        """True when over the last ``success.window`` s the tip stays within
        ``success.radius`` of the target (and, for the cart-pole, the cart within
        ``success.cart_limit`` of the middle). Judged on the observed states."""
        return self.physics.success.holds(rollout, self.cost, self.dt)

    def in_bounds(self, states) -> bool:
        """False when any state is non-finite or beyond :attr:`state_limits`."""
        s = np.asarray(states, dtype=float)
        return bool(np.all(np.isfinite(s)) and np.all(np.abs(s) <= self.state_limits))

    def energy(self, x) -> np.ndarray:
        """Total mechanical energy (J) of the *real* system (spring/band included), (...)."""
        return np.asarray(self.physics.energy(jnp.asarray(x, dtype=float), self._real_params))

    # ---- simplified model ------------------------------------------------------
    @cached_property
    def simplified_config(self) -> Config:
        """The configuration of the simplified model: this one with ``k = 0``
        and the :attr:`model_error` values (validated like any config)."""
        return dataclasses.replace(self.config, k=0.0, **dict(self.model_error))

    def simplified_step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """One control period of the simplified model (pure JAX).

        ``x`` (D,), ``u`` (F,) or scalar, clipped to ``±u_max`` and held;
        ``config.substeps`` RK4 sub-steps. Jit-, vmap- and grad-able.
        """
        return self.simplified_step_forced(x, u, no_force)

    def simplified_step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """:meth:`simplified_step` with a force ``force(x, u)`` (F,) added where the control acts.

        The simplified model's ``dx/dt = g(x, u)`` becomes
        ``g(x, u + force(x, u))``, with ``u = clip(u, ±u_max)`` held over the
        period and ``force`` evaluated at every stage of the integration from
        the stage's state, so a force that depends on the state (a band's
        ``-k x_c``) acts as it does in continuous time. The control is
        clipped, the force is not (a band can pull harder than the motor).
        The channel of the residual learner's fitted correction
        (:mod:`simpilco.learners.correction`).
        """
        u = jnp.clip(jnp.reshape(jnp.asarray(u, dtype=float), (-1,)), -self.u_max, self.u_max)
        derivative = self.physics.derivative

        def forced(xi, ui, params):
            return derivative(xi, ui + force(xi, ui), params)

        return rk4_hold_step(
            forced,
            x,
            u,
            self.physics.params(self.simplified_config),
            self.dt,
            jnp.inf,
            self.config.substeps,
        )

    def simplified_trajectory(self, x0: jax.Array, controls: jax.Array) -> jax.Array:
        """States (H+1, D) of the simplified model from ``x0`` under ``controls`` (H, F)."""

        return open_loop_trajectory(self.simplified_step, x0, controls)

    # ---- real system -------------------------------------------------------------
    @cached_property
    def _real_params(self) -> dict[str, jax.Array]:
        return {k: jnp.asarray(v) for k, v in self.physics.params(self.config).items()}

    def _real_step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """True next state of the real system (for the rollout and the Gym env only)."""
        out = jit_rk4_hold_step(
            self.physics.derivative,
            x,
            u,
            self._real_params,
            self.dt,
            self.u_max,
            substeps=self.config.substeps,
        )
        return np.asarray(out)

    def _control(self, policy: Callable, obs: np.ndarray, t: int) -> np.ndarray:
        u = np.asarray(policy(obs.copy()), dtype=float).reshape(-1)
        if u.size != self.control_dim:
            raise ConfigError(
                f"policy must return {self.control_dim} control value(s), got shape {u.shape}"
            )
        if not np.all(np.isfinite(u)):
            raise ConfigError(f"policy returned a non-finite control {u} at step {t}")
        return np.clip(u, -self.u_max, self.u_max)

    def real_rollout(self, policy: Callable, seed: int, x0=None) -> Rollout:
        """Run ``policy`` on the real system for :attr:`horizon` control periods.

        Args:
            policy: plain callable, observed state (D,) -> control (F,) or scalar,
                called once per period; its output is clipped to ``±u_max`` and
                held over the period.
            seed: seeds ``numpy.random.default_rng``, which draws the initial
                state (when ``x0`` is None) and then the measurement noise.
            x0: true initial state (D,); default a draw from ``N(init_mean, init_cov)``.

        Returns:
            a :class:`Rollout` of observed states ``x_t + N(0, noise_std^2)``,
            applied controls and times.
        """
        rng = np.random.default_rng(seed)
        D, H = self.state_dim, self.horizon
        x = self.sample_initial_state(rng) if x0 is None else np.array(x0, dtype=float)
        if x.shape != (D,):
            raise ConfigError(f"x0 must have shape ({D},), got {x.shape}")
        noise = self.config.noise_std
        states = np.empty((H + 1, D))
        controls = np.empty((H, self.control_dim))
        for t in range(H + 1):
            states[t] = x + noise * rng.standard_normal(D)
            if t == H:
                break
            controls[t] = self._control(policy, states[t], t)
            x = self._real_step(x, controls[t])
        return Rollout(states, controls, self.dt * np.arange(H + 1))
