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
or remote. What it returns is checked (:func:`checked_rollout`):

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
import importlib
import importlib.util
import inspect
import math
import numbers
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems.integrate import Force, no_force, open_loop_trajectory, rk4_hold_step
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec, SuccessSpec

__all__ = [
    "RolloutError",
    "UserSystem",
    "UserSystemConfig",
    "checked_rollout",
    "is_user_spec",
    "load_user_system",
]


class RolloutError(ConfigError):
    """The real system's rollout callable raised or returned something unusable.

    Nothing was recorded for that rollout; the run directory holds every
    earlier one and ``simpilco resume`` retries it.
    """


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


def _real(label: str, value: object, *, gt: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{label} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out) or (gt is not None and not out > gt):
        bound = "finite" if gt is None else f"finite and > {gt:g}"
        raise ConfigError(f"{label} must be {bound}, got {value!r}")
    return out


def _positive_int(label: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ConfigError(f"{label} must be an integer >= 1, got {value!r}")
    return int(value)


def _vector(label: str, value: object, dim: int | None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{label} must be a sequence of numbers, got {value!r}") from None
    if arr.ndim != 1 or (dim is not None and arr.shape != (dim,)):
        want = f"({dim},)" if dim is not None else "one-dimensional"
        raise ConfigError(f"{label} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{label} must be finite, got {value!r}")
    return arr


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


class _Required:
    """Default of a required :class:`UserSystem` field (so a missing one is a ConfigError)."""

    def __repr__(self) -> str:
        return "<required>"


REQUIRED: Any = _Required()


@dataclass(frozen=True, eq=False, kw_only=True)
class UserSystem:
    """A system you describe: simplified model in JAX, real system as a rollout callable.

    Keyword arguments only; see the module docstring for the contract of each callable.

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
            cost's target; lets the ``difference`` learner anchor its initial
            policy with an LQR there.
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
    success: SuccessSpec | Callable[[Rollout], bool] = field(default_factory=SuccessSpec)
    state_limits: Any = None
    goal_state: Any = None
    _spec: str = field(default="", init=False, repr=False)
    _source: str = field(default="", init=False, repr=False)
    _overrides: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        missing = [f.name for f in dataclasses.fields(self) if getattr(self, f.name) is REQUIRED]
        if missing:
            raise ConfigError(f"UserSystem is missing required field(s): {', '.join(missing)}")
        self._validate()

    # ---- validation ------------------------------------------------------------
    def _validate(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name must be a non-empty string, got {self.name!r}")
        set_ = self._set
        set_("dt", _real("dt (control period, s)", self.dt, gt=0.0))
        set_("horizon", _positive_int("horizon (control periods per rollout)", self.horizon))
        set_("u_max", _real("u_max (control limit)", self.u_max, gt=0.0))
        set_("control_dim", _positive_int("control_dim", self.control_dim))
        set_("substeps", _positive_int("substeps (RK4 sub-steps per period)", self.substeps))
        mean = _vector("init_mean", self.init_mean, None)
        D = len(mean)
        if D == 0:
            raise ConfigError("init_mean must have at least one coordinate")
        mean.setflags(write=False)
        set_("init_mean", mean)
        try:
            std = np.broadcast_to(np.array(self.init_std, dtype=float), (D,)).copy()
        except (TypeError, ValueError):
            std = np.array([np.nan])
        if not (np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise ConfigError(
                f"init_std must be >= 0 and finite (a number or ({D},)), got {self.init_std!r}"
            )
        set_("init_std", std)
        angles = tuple(self.angle_indices)
        if len(set(angles)) != len(angles) or not all(
            isinstance(a, numbers.Integral) and 0 <= a < D for a in angles
        ):
            raise ConfigError(
                f"angle_indices must be distinct integers in [0, {D}), got {self.angle_indices!r}"
            )
        set_("angle_indices", tuple(int(a) for a in angles))
        set_("state_names", self._names("state_names", self.state_names, D, "x"))
        F = self.control_dim
        set_("control_names", self._names("control_names", self.control_names, F, "u"))
        limits = np.full(D, np.inf) if self.state_limits is None else self.state_limits
        set_("state_limits", _positive_limits(limits, D))
        if self.goal_state is not None:
            set_("goal_state", _vector("goal_state", self.goal_state, D))
        self._validate_cost(D)
        if not (isinstance(self.success, SuccessSpec) or callable(self.success)):
            raise ConfigError("success must be a SuccessSpec or a callable Rollout -> bool")
        if not callable(self.rollout):
            raise ConfigError("rollout must be a callable (policy, seed[, x0]) -> Rollout")
        self._validate_dynamics(D, F)

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # frozen: normalise the fields once, here

    @staticmethod
    def _names(label: str, names, n: int, prefix: str) -> tuple[str, ...]:
        if names is None:
            return tuple(f"{prefix}{i}" for i in range(n))
        names = tuple(str(s) for s in names)
        if len(names) != n:
            raise ConfigError(f"{label} must have {n} entries, got {len(names)}")
        return names

    def _validate_cost(self, D: int) -> None:
        c = self.cost
        if not isinstance(c, CostSpec):
            raise ConfigError(f"cost must be a CostSpec, got {type(c).__name__}")
        if tuple(c.angle_indices) != self.angle_indices:
            raise ConfigError(
                f"cost.angle_indices {tuple(c.angle_indices)} must equal angle_indices "
                f"{self.angle_indices}"
            )
        width = 2 * len(self.angle_indices) + D
        M = np.asarray(c.tip_matrix, dtype=float)
        if M.ndim != 2 or M.shape[1] != width:
            raise ConfigError(
                f"cost.tip_matrix must have shape (P, {width}) = (P, D + 2 * len(angle_indices)), "
                f"got {M.shape}"
            )
        _vector("cost.target", c.target, M.shape[0])
        _real("cost.width", c.width, gt=0.0)

    def _validate_dynamics(self, D: int, F: int) -> None:
        given = [k for k in ("derivative", "step") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ConfigError(
                "give exactly one simplified model: derivative=(x, u) -> dx/dt or "
                f"step=(x, u) -> x_next; got {', '.join(given) or 'neither'}"
            )
        kind = given[0]
        fn = getattr(self, kind)
        if not callable(fn):
            raise ConfigError(f"{kind} must be a callable (x, u) -> array of shape ({D},)")
        x = jax.ShapeDtypeStruct((D,), jnp.float64)
        u = jax.ShapeDtypeStruct((F,), jnp.float64)
        label = f"the simplified model {kind}={getattr(fn, '__name__', repr(fn))}"
        try:
            out = jax.eval_shape(fn, x, u)
        except Exception as exc:
            raise ConfigError(
                f"{label} is not traceable by JAX ({_first_line(exc)}); write it with "
                "jax.numpy on its inputs (no NumPy, float() or Python `if` on values; use "
                "jnp.where)"
            ) from exc
        shape = getattr(out, "shape", None)
        if shape != (D,):
            raise ConfigError(
                f"{label} must return an array of shape ({D},) for x ({D},) and u ({F},), "
                f"got {shape if shape is not None else type(out).__name__}"
            )
        nxt = np.asarray(jax.jit(self.simplified_step)(self.init_mean, np.zeros(F)))
        if not np.all(np.isfinite(nxt)):
            raise ConfigError(f"{label} gives a non-finite state {nxt} from init_mean with u = 0")

    # ---- loading ------------------------------------------------------------------
    def _loaded_as(self, spec: str, source: str, overrides: Mapping[str, Any]) -> UserSystem:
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
        success = (
            repr(self.success)
            if isinstance(self.success, SuccessSpec)
            else f"callable {getattr(self.success, '__qualname__', repr(self.success))}"
        )
        return UserSystemConfig(
            spec=self._spec,
            source=self._source,
            overrides=dict(self._overrides),
            name=self.name,
            dynamics="derivative (RK4)" if self.derivative is not None else "step",
            dt=self.dt,
            horizon=self.horizon,
            u_max=self.u_max,
            substeps=self.substeps,
            state_names=self.state_names,
            control_names=self.control_names,
            angle_indices=self.angle_indices,
            init_mean=tuple(float(v) for v in self.init_mean),
            init_std=tuple(float(v) for v in self.init_std),
            cost_tip_matrix=np.asarray(self.cost.tip_matrix, dtype=float).tolist(),
            cost_target=np.asarray(self.cost.target, dtype=float).tolist(),
            cost_width=float(self.cost.width),
            success=success,
        )

    # ---- the System interface --------------------------------------------------------
    @property
    def state_dim(self) -> int:
        """D, the number of state coordinates."""
        return len(self.init_mean)

    @cached_property
    def init_cov(self) -> np.ndarray:
        """(D, D) initial covariance ``diag(init_std^2)``."""
        cov = np.diag(self.init_std**2)
        cov.setflags(write=False)
        return cov

    def sample_initial_states(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, D)`` independent draws from ``N(init_mean, init_cov)``."""
        return self.init_mean + self.init_std * rng.standard_normal((n, self.state_dim))

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """One draw from ``N(init_mean, init_cov)``."""
        return self.sample_initial_states(rng, 1)[0]

    def tip(self, states) -> np.ndarray:
        """The cost's "tip" ``M z`` (N, P) of states (N, D)."""
        return self.cost.tip(np.asarray(states, dtype=float))

    def cost_of(self, states) -> np.ndarray:
        """Per-state saturating cost (N,) of states (N, D)."""
        return self.cost.cost(np.asarray(states, dtype=float))

    def is_success(self, rollout: Rollout) -> bool:
        """The success test on the observed states (see :attr:`success`)."""
        if not isinstance(self.success, SuccessSpec):
            return bool(self.success(rollout))
        return self.success.holds(rollout, self.cost, self.dt)

    def in_bounds(self, states) -> bool:
        """False when any state is non-finite or beyond :attr:`state_limits`."""
        s = np.asarray(states, dtype=float)
        return bool(np.all(np.isfinite(s)) and np.all(np.abs(s) <= self.state_limits))

    def simplified_step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """One control period of the simplified model; ``u`` clipped to ``±u_max``."""
        return self.simplified_step_forced(x, u, no_force)

    def simplified_step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """As :meth:`System.simplified_step_forced`: ``force(x, u)`` (F,) added to the clipped
        control, at every integration stage for a ``derivative``; a model given as a
        discrete ``step`` has no stages, so there the force at ``(x, u)`` is held."""
        x = jnp.asarray(x, dtype=float)
        u = jnp.clip(jnp.reshape(jnp.asarray(u, dtype=x.dtype), (-1,)), -self.u_max, self.u_max)
        if self.derivative is not None:
            deriv = self.derivative
            return rk4_hold_step(
                lambda xi, ui, _p: deriv(xi, ui + force(xi, ui)),
                x,
                u,
                {},
                self.dt,
                jnp.inf,
                self.substeps,
            )
        return jnp.asarray(self.step(x, u + force(x, u)), dtype=x.dtype)

    def simplified_trajectory(self, x0: jax.Array, controls: jax.Array) -> jax.Array:
        """States (H+1, D) of the simplified model from ``x0`` under ``controls`` (H, F)."""

        return open_loop_trajectory(self.simplified_step, x0, controls)

    def real_rollout(self, policy: Callable, seed: int, x0=None) -> Rollout:
        """Run ``policy`` on the real system through ``rollout``, checked.

        The policy handed to the callable returns a float array (F,) clipped
        to ``±u_max``. See :func:`checked_rollout` for what is accepted.

        Raises:
            RolloutError: the callable raised or returned unusable data.
        """
        F, u_max = self.control_dim, self.u_max

        def act(state):
            u = np.asarray(policy(np.asarray(state, dtype=float)), dtype=float).reshape(-1)
            if u.size != F:
                raise ConfigError(f"policy must return {F} control value(s), got {u.shape}")
            return np.clip(u, -u_max, u_max)

        args = (act, int(seed)) if x0 is None else (act, int(seed), np.asarray(x0, dtype=float))
        if x0 is not None and not _accepts(self.rollout, 3):
            raise ConfigError(
                f"the rollout of {self.name} takes no x0: define it as (policy, seed, x0)"
            )
        try:
            out = self.rollout(*args)
        except Exception as exc:
            raise RolloutError(
                f"the real rollout of {self.name} (seed {seed}) raised {_first_line(exc)}; "
                "nothing was recorded for it, and `simpilco resume RUN` retries it"
            ) from exc
        return checked_rollout(out, self.horizon, self.state_dim, F, self.dt, self.name)


def _positive_limits(value, D: int) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.array(value, dtype=float), (D,)).copy()
    except (TypeError, ValueError):
        arr = np.array([np.nan])
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ConfigError(f"state_limits must be > 0 (inf: unbounded), got {value!r}")
    return arr


def _accepts(fn: Callable, n: int) -> bool:
    try:
        inspect.signature(fn).bind(*range(n))
    except TypeError:
        return False
    except ValueError:  # no signature (builtins): assume it does
        return True
    return True


def checked_rollout(out: Any, horizon: int, D: int, F: int, dt: float, name: str) -> Rollout:
    """Turn what a rollout callable returned into a :class:`Rollout` of exactly ``horizon`` steps.

    Accepts a :class:`Rollout` or ``(states (n+1, D), controls (n, F)[, times (n+1,)])``
    (``controls`` may be 1-D when F = 1); times default to ``dt * arange(n + 1)``.
    A short rollout (``n < horizon``) is padded with NaN states and controls,
    which the learner records as a failed rollout.

    Raises:
        RolloutError: wrong type or shapes, ``n > horizon``, non-finite controls
            or times.
    """
    where = f"the real rollout of {name}"
    if isinstance(out, Rollout):
        states, controls, times = out.states, out.controls, out.times
    elif isinstance(out, tuple | list) and len(out) in (2, 3):
        states, controls = out[0], out[1]
        times = out[2] if len(out) == 3 else None
    else:
        raise RolloutError(
            f"{where} must return a Rollout or (states, controls[, times]), "
            f"got {type(out).__name__}"
        )
    try:
        states = np.array(states, dtype=float)
        controls = np.array(controls, dtype=float)
        times = None if times is None else np.array(times, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RolloutError(f"{where} returned arrays that are not numeric: {exc}") from None
    if F == 1 and controls.ndim == 1:
        controls = controls[:, None]
    n = len(controls) if controls.ndim == 2 else -1
    if states.ndim != 2 or states.shape[1] != D or controls.ndim != 2 or controls.shape[1] != F:
        raise RolloutError(
            f"{where} returned states of shape {states.shape} and controls of shape "
            f"{controls.shape}; expected (H+1, {D}) and (H, {F}) with H = {horizon}"
        )
    if len(states) != n + 1 or (times is not None and times.shape != (n + 1,)):
        shown = "" if times is None else f", {times.shape} times"
        raise RolloutError(
            f"{where} returned {len(states)} states and {n} controls{shown}; "
            f"a rollout has one more state (and time) than controls"
        )
    if n > horizon:
        raise RolloutError(f"{where} returned {n} steps, more than the horizon H = {horizon}")
    if not np.all(np.isfinite(controls)) or (times is not None and not np.all(np.isfinite(times))):
        raise RolloutError(f"{where} returned non-finite applied controls or times")
    if times is None:
        times = dt * np.arange(n + 1)
    if n < horizon:
        warnings.warn(
            f"{where} stopped after {n} of {horizon} steps; padded with NaN and recorded as failed",
            RuntimeWarning,
            stacklevel=3,
        )
        pad = horizon - n
        states = np.concatenate([states, np.full((pad, D), np.nan)])
        controls = np.concatenate([controls, np.full((pad, F), np.nan)])
        times = np.concatenate([times, times[-1] + dt * np.arange(1, pad + 1)])
    return Rollout(states, controls, times)


# ---- loading a factory -------------------------------------------------------------


def is_user_spec(name: str) -> bool:
    """Whether ``name`` has the ``file.py:factory`` / ``module:factory`` form."""
    head, sep, tail = name.rpartition(":")
    return bool(sep and head and tail)


def _load_module(target: str, spec: str) -> tuple[Any, str]:
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser().resolve()
        if not path.is_file():
            raise ConfigError(
                f"system file {target} not found (from --system {spec!r}; a relative path is "
                f"relative to the working directory, here {Path.cwd()})"
            )
        module_name = f"simpilco_user_{path.stem}_{abs(hash(str(path))):x}"
        if module_name in sys.modules:
            return sys.modules[module_name], str(path)
        loader = importlib.util.spec_from_file_location(module_name, path)
        if loader is None or loader.loader is None:
            raise ConfigError(f"cannot import {path} as Python (from --system {spec!r})")
        module = importlib.util.module_from_spec(loader)
        sys.modules[module_name] = module
        try:
            loader.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[module_name]
            raise ConfigError(f"importing {path} failed: {_first_line(exc)}") from exc
        return module, str(path)
    try:
        return importlib.import_module(target), ""
    except ImportError as exc:
        raise ConfigError(
            f"cannot import module {target!r} (from --system {spec!r}): {_first_line(exc)}"
        ) from exc


def load_user_system(spec: str, **overrides: Any):
    """Call the factory named by ``spec`` with ``overrides`` and return its system.

    Args:
        spec: ``"path/to/file.py:factory"`` or ``"package.module:factory"``.
        **overrides: keyword arguments for the factory (``--set FIELD=VALUE``).

    Returns:
        the :class:`UserSystem` (or built-in ``System``) the factory returned;
        a :class:`UserSystem` remembers ``spec`` in its :attr:`~UserSystem.config`.

    Raises:
        ConfigError: the file or module cannot be imported, has no such
            factory, the factory rejects the overrides, raises, or returns
            something else than a system.
    """
    from simpilco.systems.system import System

    target, _, attr = spec.rpartition(":")
    module, source = _load_module(target, spec)
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(
            f"{target} has no callable {attr!r}; define `def {attr}(**overrides)` returning "
            "a simpilco.systems.UserSystem"
        )
    try:
        inspect.signature(factory).bind(**overrides)
    except TypeError as exc:
        params = ", ".join(inspect.signature(factory).parameters) or "none"
        raise ConfigError(
            f"{attr} does not accept {', '.join(sorted(overrides))} ({exc}); its parameters: "
            f"{params}"
        ) from None
    system = factory(**overrides)
    if isinstance(system, UserSystem):
        return system._loaded_as(spec, source, overrides)
    if isinstance(system, System):
        return system
    raise ConfigError(
        f"{spec} must return a simpilco.systems.UserSystem, got {type(system).__name__}"
    )
