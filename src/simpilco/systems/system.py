"""A named system: its real version (rollouts only) and its simplified model.

The *real* system is reachable only through :meth:`System.real_rollout`, the
call a hardware driver would answer: a policy goes in, observed states and
applied controls come out (:class:`~simpilco.systems.simulator.Simulator`).
The *simplified* model is the same system with the stiffness ``k`` set to 0
(no spring, no band) and, for a system with a model error
(:attr:`System.model_error`, the ``*-mismatch`` configurations), some
physical parameters replaced by wrong values; every other parameter is equal.
It is given in closed form as the pure JAX function :meth:`System.simplified_step`
(:class:`~simpilco.systems.models.RK4Model` of the family's derivative).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import jax
import jax.numpy as jnp
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.errors import ConfigError
from simpilco.systems.cartpole import CARTPOLE
from simpilco.systems.composed import ComposedSystem
from simpilco.systems.configs import CartPoleBandConfig, Config, PendulumSpringConfig
from simpilco.systems.models import RK4Model
from simpilco.systems.pendulum import PENDULUM
from simpilco.systems.simulator import Simulator
from simpilco.systems.spec import Physics
from simpilco.systems.task import Task

__all__ = ["System"]

_PHYSICS: dict[type, Physics] = {PendulumSpringConfig: PENDULUM, CartPoleBandConfig: CARTPOLE}


def _task(config: Config, physics: Physics) -> Task:
    """The task of a configuration: horizon ``round(duration / dt)``, ``init_cov =
    diag(init_std^2)`` and the upright goal (angles pi, the rest 0)."""
    D = len(physics.state_names)
    std = np.broadcast_to(np.asarray(config.init_std, dtype=float), (D,))
    goal = np.zeros(D)
    goal[list(physics.angle_indices)] = np.pi
    return Task(
        state_names=physics.state_names,
        control_names=physics.control_names,
        angle_indices=physics.angle_indices,
        dt=config.dt,
        horizon=config.horizon,
        u_max=config.u_max,
        init_mean=np.array(config.init_mean, dtype=float),
        init_cov=np.diag(std**2),
        cost=physics.cost(config),
        success=physics.success,
        state_limits=np.array(physics.state_limits, dtype=float),
        goal_state=goal,
    )


@dataclass(frozen=True)
class System(ComposedSystem):
    """A system with its configuration; see the module docstring.

    Equal (and hashed) by ``name``, ``config`` and ``model_error``; the
    parts built from them (``physics``, ``task``, ``model``, ``real``) follow.

    Attributes:
        name: the named configuration it came from (overrides appended).
        config: a :class:`PendulumSpringConfig` or :class:`CartPoleBandConfig`.
        model_error: ``(field, value)`` pairs: physical parameters (a field of
            the config's ``PHYSICAL_FIELDS``) that the simplified model has
            wrong, e.g. ``(("m", 0.75), ("b", 0.0))``; empty: only ``k`` differs.
        physics: the family's equations and records.
        task: initial distribution, horizon, cost, success test, bounds.
        model: the simplified model, RK4 on the :attr:`simplified_config`'s parameters.
        real: the simulated real system, on the :attr:`config`'s parameters.
    """

    name: str
    config: Config
    model_error: tuple[tuple[str, float], ...] = ()
    physics: Physics = field(init=False, repr=False, compare=False)
    task: Task = field(init=False, repr=False, compare=False)
    model: RK4Model = field(init=False, repr=False, compare=False)
    real: Simulator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        physics = _PHYSICS.get(type(self.config))
        if physics is None:
            raise ConfigError(f"config must be one of {sorted(c.__name__ for c in _PHYSICS)}")
        allowed = type(self.config).PHYSICAL_FIELDS
        for name, _ in self.model_error:
            if name not in allowed:
                raise ConfigError(
                    f"model_error names {name!r}; the simplified model's wrong parameters "
                    f"must be among {', '.join(allowed)}"
                )
        cfg, simple = self.config, self.simplified_config  # validates the wrong values now
        task = _task(cfg, physics)
        real_params = jax.tree.map(jnp.asarray, physics.params(cfg))
        parts = {
            "physics": physics,
            "task": task,
            "model": RK4Model(
                physics.derivative, physics.params(simple), cfg.dt, cfg.u_max, cfg.substeps
            ),
            "real": Simulator(physics.derivative, real_params, task, cfg.substeps, cfg.noise_std),
        }
        for key, value in parts.items():
            object.__setattr__(self, key, value)

    @cached_property
    def simplified_config(self) -> Config:
        """The configuration of the simplified model: this one with ``k = 0``
        and the :attr:`model_error` values (validated like any config)."""
        return dataclasses.replace(self.config, k=0.0, **dict(self.model_error))

    @property
    def success_radius(self) -> float:
        """Tip distance (m) from the target allowed over the last second: 0.1 m."""
        return self.physics.success.radius

    @property
    def scale_parameters(self) -> tuple[str, ...]:
        """The simplified model's positive physical scales (masses, lengths) that a
        calibration may rescale, :attr:`Physics.scale_parameters`."""
        return self.physics.scale_parameters

    @property
    def scale_values(self) -> tuple[float, ...]:
        """The simplified model's values of :attr:`scale_parameters`."""
        return tuple(float(getattr(self.model.params, name)) for name in self.scale_parameters)

    def rescaled_model(self, log_scales) -> RK4Model:
        """The simplified model with parameter ``scale_parameters[i]`` multiplied by
        ``exp(log_scales[i])``; ``log_scales`` (S,) may be traced, so one compiled
        program serves every value."""
        params = self.model.params
        scaled = {
            name: getattr(params, name) * jnp.exp(log_scales[i])
            for i, name in enumerate(self.scale_parameters)
        }
        return dataclasses.replace(self.model, params=dataclasses.replace(params, **scaled))

    def _real_step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """True next state of the real system (:meth:`Simulator.step`), for tests that
        compare a model with the real dynamics one period at a time."""
        return self.real.step(x, u)

    def energy(self, x) -> np.ndarray:
        """Total mechanical energy (J) of the *real* system (spring/band included), (...)."""
        return np.asarray(self.physics.energy(jnp.asarray(x, dtype=float), self.real.params))
