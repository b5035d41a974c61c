"""User-defined systems: your real system and your simplified model, without editing simpilco.

A :class:`UserSystem` is what a factory returns::

    # my_robot.py
    import jax.numpy as jnp
    from simpilco.systems import CostSpec, UserSystem

    def make_system(mass=1.0):
        def derivative(x, u):             # simplified model, continuous time, pure JAX
            return jnp.stack([-9.81 * jnp.sin(x[1]) + u[0] / mass, x[0]])

        return UserSystem(
            name="my-robot", dt=0.1, horizon=40, u_max=2.0,
            init_mean=(0.0, 0.0), init_std=0.1, angle_indices=(1,),
            cost=CostSpec(tip, target, width, (1,)),
            derivative=derivative,        # or step=f(x, u) -> next state
            rollout=run_on_hardware,      # the real system: (policy, seed) -> Rollout
        )

and ``simpilco learn --system my_robot.py:make_system`` (or
``package.module:make_system``) learns it; ``--set mass=1.2`` becomes
``make_system(mass=1.2)``. The spec string is stored in the run's
``config.json``, so ``simpilco resume`` reloads the same factory (from
the same working directory, or give an absolute path).

**Simplified model.** Exactly one of

* ``derivative(x, u) -> dx/dt`` (continuous time): one control period is
  ``substeps`` RK4 steps of size ``dt / substeps`` with ``u`` held
  (:func:`~simpilco.systems.integrate.rk4_hold_step`), as for the built-in
  systems;
* ``step(x, u) -> x_next`` (discrete time, one control period).

Both take ``x`` (D,) and ``u`` (F,), already clipped to ``[-u_max, u_max]``,
and must be pure JAX (``jax.numpy``, no NumPy or ``float()`` on their
inputs, ``jnp.where`` instead of a Python ``if`` on values): they are
traced, jitted and vmapped by the learners. Construction checks this with
``jax.eval_shape`` and one jitted evaluation at ``init_mean``.

**Real system.** ``rollout(policy, seed)`` (or ``(policy, seed, x0)``)
runs ``policy`` (observed state (D,) -> control (F,), NumPy) for
``horizon`` control periods and returns a
:class:`~simpilco.systems.rollout.Rollout` or a tuple ``(states, controls)``
/ ``(states, controls, times)`` with ``H + 1`` observed states and ``H``
applied controls. It is called outside jit and may be slow, interactive
or remote. What it returns is checked
(:func:`~simpilco.systems.user_rollout.checked_rollout`):

* it raises, returns the wrong type or shapes, non-finite controls, or
  more than ``horizon`` steps: :class:`RolloutError` naming what was wrong.
  Nothing is recorded for that rollout, every earlier one is on disk, and
  ``simpilco resume`` retries it with the same seed;
* it returns non-finite states, or fewer than ``horizon`` steps (an
  emergency stop): the rollout is kept, padded with NaN to the horizon, and
  the learner records it as *failed* (on disk, excluded from GP training).

**Cost and success.** ``cost`` is PILCO's saturating cost
``1 - exp(-|M z - p*|^2 / (2 w^2))`` on the augmented state
``z = [x, sin(x_a), cos(x_a)]`` (:class:`~simpilco.systems.spec.CostSpec`;
``M`` may have any number of rows, a "tip" in any feature space). The
success test is a :class:`~simpilco.systems.spec.SuccessSpec` (the tip
stays within ``radius`` of the target over the last ``window`` seconds) or
any callable ``Rollout -> bool``.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.errors import ConfigError
from simpilco.systems import validate as v
from simpilco.systems.composed import ComposedSystem
from simpilco.systems.models import DiscreteModel, RK4Model
from simpilco.systems.protocols import SimplifiedModel
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec, SuccessSpec
from simpilco.systems.task import Task
from simpilco.systems.user_rollout import CheckedRollout, first_line

__all__ = ["UserSystem", "UserSystemConfig"]


@dataclass(frozen=True)
class UserSystemConfig:
    """The JSON-able description of a :class:`UserSystem` written to ``config.json``.

    Attributes:
        spec: how it was loaded (``"file.py:factory"`` or ``"module:factory"``;
            ``""`` when built in Python).
        source: absolute path of the factory's file ("" for a module spec).
        overrides: keyword arguments the factory was called with.
        The rest mirror the :class:`UserSystem` fields.
    """

    spec: str
    source: str
    overrides: dict[str, Any]
    name: str
    dynamics: str
    dt: float
    horizon: int
    u_max: float
    substeps: int
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    angle_indices: tuple[int, ...]
    init_mean: tuple[float, ...]
    init_std: tuple[float, ...]
    cost_tip_matrix: list[list[float]]
    cost_target: list[float]
    cost_width: float
    success: str

    @classmethod
    def of(
        cls, system: UserSystem, spec: str, source: str, overrides: Mapping[str, Any]
    ) -> UserSystemConfig:
        """The description of ``system``, loaded by ``spec`` from ``source`` with ``overrides``."""
        success = (
            repr(system.success)
            if isinstance(system.success, SuccessSpec)
            else f"callable {getattr(system.success, '__qualname__', repr(system.success))}"
        )
        return cls(
            spec=spec,
            source=source,
            overrides=dict(overrides),
            name=system.name,
            dynamics="derivative (RK4)" if system.derivative is not None else "step",
            dt=system.dt,
            horizon=system.horizon,
            u_max=system.u_max,
            substeps=system.substeps,
            state_names=system.state_names,
            control_names=system.control_names,
            angle_indices=system.angle_indices,
            init_mean=tuple(float(x) for x in system.init_mean),
            init_std=tuple(float(x) for x in system.init_std),
            cost_tip_matrix=np.asarray(system.cost.tip_matrix, dtype=float).tolist(),
            cost_target=np.asarray(system.cost.target, dtype=float).tolist(),
            cost_width=float(system.cost.width),
            success=success,
        )


class _Required:
    """Default of a required :class:`UserSystem` field (so a missing one is a ConfigError)."""

    def __repr__(self) -> str:
        return "<required>"


REQUIRED: Any = _Required()


def _check_cost(cost: object, angles: tuple[int, ...], D: int) -> None:
    """A :class:`CostSpec` on the augmented state ``(D + 2 A,)`` with these angles."""
    if not isinstance(cost, CostSpec):
        raise ConfigError(f"cost must be a CostSpec, got {type(cost).__name__}")
    if tuple(cost.angle_indices) != angles:
        raise ConfigError(
            f"cost.angle_indices {tuple(cost.angle_indices)} must equal angle_indices {angles}"
        )
    width = 2 * len(angles) + D
    M = np.asarray(cost.tip_matrix, dtype=float)
    if M.ndim != 2 or M.shape[1] != width:
        raise ConfigError(
            f"cost.tip_matrix must have shape (P, {width}) = (P, D + 2 * len(angle_indices)), "
            f"got {M.shape}"
        )
    v.vector("cost.target", cost.target, M.shape[0])
    v.real("cost.width", cost.width, gt=0.0)


def _ignoring_params(derivative: Callable[[jax.Array, jax.Array], jax.Array]):
    """``(x, u) -> dx/dt`` as the ``(x, u, params) -> dx/dt`` an :class:`RK4Model` calls."""

    def with_params(x, u, _params):
        return derivative(x, u)

    return with_params


def _simplified_model(system: UserSystem, D: int, F: int) -> SimplifiedModel:
    """The model of ``derivative`` or ``step``, checked to trace to a (D,) state with JAX."""
    candidates = (("derivative", system.derivative), ("step", system.step))
    given = [(kind, fn) for kind, fn in candidates if fn is not None]
    if len(given) != 1:
        raise ConfigError(
            "give exactly one simplified model: derivative=(x, u) -> dx/dt or "
            f"step=(x, u) -> x_next; got {', '.join(k for k, _ in given) or 'neither'}"
        )
    kind, fn = given[0]
    if not callable(fn):
        raise ConfigError(f"{kind} must be a callable (x, u) -> array of shape ({D},)")
    x = jax.ShapeDtypeStruct((D,), jnp.float64)
    u = jax.ShapeDtypeStruct((F,), jnp.float64)
    label = f"the simplified model {kind}={getattr(fn, '__name__', repr(fn))}"
    try:
        out = jax.eval_shape(fn, x, u)
    except Exception as exc:
        raise ConfigError(
            f"{label} is not traceable by JAX ({first_line(exc)}); write it with "
            "jax.numpy on its inputs (no NumPy, float() or Python `if` on values; use "
            "jnp.where)"
        ) from exc
    shape = getattr(out, "shape", None)
    if shape != (D,):
        raise ConfigError(
            f"{label} must return an array of shape ({D},) for x ({D},) and u ({F},), "
            f"got {shape if shape is not None else type(out).__name__}"
        )
    if kind == "step":
        model: SimplifiedModel = DiscreteModel(fn, system.u_max)
    else:
        model = RK4Model(_ignoring_params(fn), (), system.dt, system.u_max, system.substeps)
    nxt = np.asarray(jax.jit(model.step)(system.init_mean, np.zeros(F)))
    if not np.all(np.isfinite(nxt)):
        raise ConfigError(f"{label} gives a non-finite state {nxt} from init_mean with u = 0")
    return model


@dataclass(frozen=True, eq=False, kw_only=True)
class UserSystem(ComposedSystem):
    """A system you describe: simplified model in JAX, real system as a rollout callable.

    Keyword arguments only; see the module docstring for the contract of each
    callable. The fields are stored checked and normalised (arrays read-only),
    and make the three parts of a :class:`~simpilco.systems.composed.ComposedSystem`:
    ``task`` (:class:`~simpilco.systems.task.Task`), ``model`` (RK4 on
    ``derivative``, or ``step``) and ``real`` (``rollout``, checked).

    Attributes:
        name: a short name shown in plots and logs (required).
        dt: control period (s), > 0 (required).
        horizon: control periods per rollout H, integer >= 1 (required).
        u_max: controls lie in ``[-u_max, u_max]`` (every coordinate), > 0 (required).
        init_mean: (D,) mean of the initial state; fixes D (required).
        cost: the saturating cost (:class:`CostSpec`); its ``angle_indices``
            must equal this system's (required).
        rollout: the real system, ``(policy, seed[, x0]) -> Rollout`` or
            ``(states, controls[, times])`` (required).
        derivative: ``(x, u) -> dx/dt`` in JAX (continuous time), or
        step: ``(x, u) -> x_next`` in JAX (discrete time); exactly one.
        init_std: standard deviation of the initial state, a number or (D,),
            >= 0; the initial covariance is ``diag(init_std^2)``.
        control_dim: F, number of controls, >= 1.
        angle_indices: state coordinates that are angles (features sin, cos).
        substeps: RK4 sub-steps per control period (``derivative`` only), >= 1.
        state_names, control_names: labels for the plots (default ``x0``.., ``u0``..).
        success: a :class:`SuccessSpec` or a callable ``Rollout -> bool``.
        state_limits: (D,) bound on ``|x_i|`` beyond which a rollout counts as
            failed (default: no bound, only non-finite states fail).
        goal_state: (D,) optional equilibrium of the simplified model at the
            cost's target; anchors the CMA-ES search of ``difference`` and
            ``residual`` at an LQR there.
        time_unit: the unit of ``dt`` and of the times in summaries and plots
            (default ``"s"``; e.g. ``"steps"`` for a period counted in
            environment steps).
    """

    name: str = REQUIRED
    dt: float = REQUIRED
    horizon: int = REQUIRED
    u_max: float = REQUIRED
    init_mean: Any = REQUIRED
    cost: CostSpec = REQUIRED
    rollout: Callable[..., Any] = REQUIRED
    derivative: Callable[[jax.Array, jax.Array], jax.Array] | None = None
    step: Callable[[jax.Array, jax.Array], jax.Array] | None = None
    init_std: Any = 0.1
    control_dim: int = 1
    angle_indices: tuple[int, ...] = ()
    substeps: int = 10
    state_names: tuple[str, ...] | None = None
    control_names: tuple[str, ...] | None = None
    success: SuccessSpec | Callable[[Rollout], bool] = SuccessSpec()
    state_limits: Any = None
    goal_state: Any = None
    time_unit: str = "s"
    task: Task = field(init=False, repr=False)
    model: SimplifiedModel = field(init=False, repr=False)
    real: CheckedRollout = field(init=False, repr=False)
    _spec: str = field(default="", init=False, repr=False)
    _source: str = field(default="", init=False, repr=False)
    _overrides: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        missing = [
            f.name for f in dataclasses.fields(self) if f.init and getattr(self, f.name) is REQUIRED
        ]
        if missing:
            raise ConfigError(f"UserSystem is missing required field(s): {', '.join(missing)}")
        set_ = self._set
        set_("name", v.text("name", self.name))
        set_("dt", v.real("dt (control period, s)", self.dt, gt=0.0))
        set_("time_unit", v.text("time_unit", self.time_unit))
        set_("horizon", v.integer("horizon (control periods per rollout)", self.horizon, ge=1))
        set_("u_max", v.real("u_max (control limit)", self.u_max, gt=0.0))
        set_("control_dim", v.integer("control_dim", self.control_dim, ge=1))
        set_("substeps", v.integer("substeps (RK4 sub-steps per period)", self.substeps, ge=1))
        mean = v.vector("init_mean", self.init_mean)
        D, F = len(mean), self.control_dim
        if D == 0:
            raise ConfigError("init_mean must have at least one coordinate")
        set_("init_mean", mean)
        set_("init_std", v.spread("init_std", self.init_std, D, ge=0.0))
        set_("angle_indices", v.indices("angle_indices", self.angle_indices, D))
        set_("state_names", v.labels("state_names", self.state_names, D, "x"))
        set_("control_names", v.labels("control_names", self.control_names, F, "u"))
        bounds = np.inf if self.state_limits is None else self.state_limits
        set_("state_limits", v.limits("state_limits", bounds, D))
        if self.goal_state is not None:
            set_("goal_state", v.vector("goal_state", self.goal_state, D))
        _check_cost(self.cost, self.angle_indices, D)
        if not (isinstance(self.success, SuccessSpec) or callable(self.success)):
            raise ConfigError("success must be a SuccessSpec or a callable Rollout -> bool")
        if not callable(self.rollout):
            raise ConfigError("rollout must be a callable (policy, seed[, x0]) -> Rollout")
        set_("model", _simplified_model(self, D, F))
        task = Task(
            state_names=self.state_names,
            control_names=self.control_names,
            angle_indices=self.angle_indices,
            dt=self.dt,
            horizon=self.horizon,
            u_max=self.u_max,
            init_mean=self.init_mean,
            init_cov=np.diag(self.init_std**2),
            cost=self.cost,
            success=self.success,
            state_limits=self.state_limits,
            goal_state=self.goal_state,
            time_unit=self.time_unit,
        )
        set_("task", task)
        set_("real", CheckedRollout(self.rollout, self.name, task))

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # frozen: normalise the fields once, here

    @property
    def model_error(self) -> tuple[tuple[str, float], ...]:
        """``()``: which parameters a user's simplified model has wrong is not known."""
        return ()

    def loaded_as(self, spec: str, source: str, overrides: Mapping[str, Any]) -> UserSystem:
        """A copy that remembers how it was loaded (for ``config.json``)."""
        out = copy.copy(self)
        object.__setattr__(out, "_spec", spec)
        object.__setattr__(out, "_source", source)
        object.__setattr__(out, "_overrides", dict(overrides))
        out.__dict__.pop("config", None)
        return out

    @cached_property
    def config(self) -> UserSystemConfig:
        """The JSON-able description (``dataclasses.asdict`` of it goes to ``config.json``)."""
        return UserSystemConfig.of(self, self._spec, self._source, self._overrides)
