"""A user's real system: their rollout callable, called and checked.

What the callable returns is turned into a :class:`Rollout` of exactly
``horizon`` steps by :func:`checked_rollout`:

* it raises, returns the wrong type or shapes, non-finite controls, or
  more than ``horizon`` steps: :class:`RolloutError` naming what was wrong;
* it returns non-finite states, or fewer than ``horizon`` steps (an
  emergency stop): the rollout is kept, padded with NaN to the horizon,
  which the learner records as a failed rollout.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems.protocols import Policy
from simpilco.systems.rollout import Rollout
from simpilco.systems.task import Task

__all__ = ["CheckedRollout", "RolloutError", "checked_rollout", "first_line"]


class RolloutError(ConfigError):
    """The real system's rollout callable raised or returned something unusable.

    Nothing was recorded for that rollout; the run directory holds every
    earlier one and ``simpilco resume`` retries it.
    """


def first_line(exc: BaseException) -> str:
    """``"ExceptionType: first line of its message"``."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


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
            stacklevel=4,
        )
        pad = horizon - n
        states = np.concatenate([states, np.full((pad, D), np.nan)])
        controls = np.concatenate([controls, np.full((pad, F), np.nan)])
        times = np.concatenate([times, times[-1] + dt * np.arange(1, pad + 1)])
    return Rollout(states, controls, times)


@dataclass(frozen=True, eq=False)
class CheckedRollout:
    """A rollout callable as a :class:`~simpilco.systems.protocols.RealSystem`.

    Attributes:
        run: ``(policy, seed[, x0]) -> Rollout`` or ``(states, controls[, times])``.
        name: the system's name, for the messages.
        task: horizon, control limit, shapes and ``dt``.
    """

    run: Callable[..., Any]
    name: str
    task: Task

    def rollout(self, policy: Policy, seed: int, x0: np.ndarray | None = None) -> Rollout:
        """Run ``policy`` through ``run``, checked (:func:`checked_rollout`).

        The policy handed to ``run`` returns a float array (F,) clipped to ``±u_max``.

        Raises:
            RolloutError: the callable raised or returned unusable data.
        """
        task = self.task
        F, u_max = task.control_dim, task.u_max

        def act(state):
            u = np.asarray(policy(np.asarray(state, dtype=float)), dtype=float).reshape(-1)
            if u.size != F:
                raise ConfigError(f"policy must return {F} control value(s), got {u.shape}")
            return np.clip(u, -u_max, u_max)

        args = (act, int(seed)) if x0 is None else (act, int(seed), np.asarray(x0, dtype=float))
        if x0 is not None and not _accepts(self.run, 3):
            raise ConfigError(
                f"the rollout of {self.name} takes no x0: define it as (policy, seed, x0)"
            )
        try:
            out = self.run(*args)
        except Exception as exc:
            raise RolloutError(
                f"the real rollout of {self.name} (seed {seed}) raised {first_line(exc)}; "
                "nothing was recorded for it, and `simpilco resume RUN` retries it"
            ) from exc
        return checked_rollout(out, task.horizon, task.state_dim, F, task.dt, self.name)
