"""Any Gymnasium environment with a ``Box`` action space as the real system.

:class:`GymRollout` is a rollout callable for :class:`~simpilco.systems.UserSystem`
(``rollout=GymRollout(...)``). One call runs one episode of ``horizon``
control periods:

.. math::

    x_t = \\mathrm{unwrap}(s(o_t)), \\qquad u_t = \\pi(x_t), \\qquad
    a_t = \\mathrm{clip}(\\alpha \\odot u_t, a_{low}, a_{high}),

where ``o_t`` is the observation, ``s`` the observation-to-state map
(identity by default), ``alpha`` the action scale, and each action is
repeated for ``repeat`` environment steps (one control period is
``repeat`` times the environment's own step). The recorded control is the
one actually applied, ``a_t / alpha``. ``unwrap`` lists state coordinates
that are angles: each is shifted by a multiple of ``2 pi`` to lie within
``pi`` of its previous value, so a recorded angle is continuous (an
observation that gives an angle only through its sine and cosine loses the
number of turns, which the GP's difference targets need).

**When the environment ends the episode.** Gymnasium tells a terminal
state of the task (``terminated``: MountainCar at its goal, CartPole's pole
fallen) from a cut (``truncated``, the ``TimeLimit``). What a termination
means is the user's to say, ``on_terminated``:

* ``"absorbing"``: the task is over in a state it stays in (a goal); the
  final state is held for the rest of the horizon with zero control, and
  the rollout is judged by the cost and success test as usual;
* ``"failure"``: the rollout ends there and is recorded as failed (padded
  with NaN, excluded from GP training);
* ``None`` (default): as ``"failure"``, with a warning naming the option.

``horizon x repeat`` must fit the environment's own ``TimeLimit``
(``env.spec.max_episode_steps``); a longer episode is refused up front
rather than cut short. The environment is created on first use from its id (or taken as
given) and reused; ``reset(env, seed, x0)`` replaces ``env.reset(seed=seed)``
where the task's initial state is not Gymnasium's (see
``examples/gym_pendulum.py``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems import validate as v

__all__ = ["GymRollout", "unwrap_angles"]


def unwrap_angles(state: np.ndarray, previous: np.ndarray | None, angles: Sequence[int]):
    """``state`` with each angle moved by ``2 pi k`` to within ``pi`` of ``previous``."""
    if previous is None or not angles:
        return state
    out = state.copy()
    idx = list(angles)
    delta = out[idx] - previous[idx]
    out[idx] = previous[idx] + (delta + np.pi) % (2 * np.pi) - np.pi
    return out


class GymRollout:
    """Episodes of a Gymnasium environment as real rollouts (see the module docstring).

    Args:
        env: an environment id (``"Pendulum-v1"``, made with ``gymnasium.make``)
            or an instance.
        horizon: control periods per episode H.
        observation_to_state: ``obs -> state (D,)``; default ``obs`` flattened.
        action_scale: ``alpha``, a number or (F,): the action is ``alpha * u``.
        repeat: environment steps per control period, >= 1.
        unwrap: state coordinates that are angles to make continuous.
        reset: ``(env, seed, x0) -> obs``; default ``env.reset(seed=seed)``
            (which cannot start at a chosen ``x0``).
        make_kwargs: keyword arguments for ``gymnasium.make`` (id only).
        on_terminated: what the environment's ``terminated`` means:
            ``"absorbing"``, ``"failure"`` or ``None`` (module docstring).

    Raises:
        ConfigError: the action space is not a ``Box``, ``horizon x repeat``
            exceeds the environment's time limit, or an argument is out of range.
    """

    TERMINATIONS = ("absorbing", "failure")

    def __init__(
        self,
        env: str | Any,
        *,
        horizon: int,
        observation_to_state: Callable[[Any], np.ndarray] | None = None,
        action_scale: float | Sequence[float] = 1.0,
        repeat: int = 1,
        unwrap: Sequence[int] = (),
        reset: Callable[[Any, int, np.ndarray | None], Any] | None = None,
        make_kwargs: dict[str, Any] | None = None,
        on_terminated: str | None = None,
    ):
        if on_terminated is not None and on_terminated not in self.TERMINATIONS:
            raise ConfigError(
                f"on_terminated must be one of {', '.join(self.TERMINATIONS)} (or None), "
                f"got {on_terminated!r}"
            )
        self.on_terminated = on_terminated
        self._env_arg = env
        self._make_kwargs = dict(make_kwargs or {})
        self._env = None if isinstance(env, str) else env
        self.horizon = v.integer("horizon", horizon, ge=1)
        self.repeat = v.integer("repeat", repeat, ge=1)
        self.action_scale = v.nonzero("action_scale", action_scale)
        self.observation_to_state = observation_to_state
        self.unwrap = tuple(int(i) for i in unwrap)
        self.reset = reset
        if self._env is not None:
            self._check_space(self._env)

    @property
    def env(self):
        """The environment (made on first use when given as an id)."""
        if self._env is None:
            import gymnasium

            self._env = gymnasium.make(self._env_arg, **self._make_kwargs)
            self._check_space(self._env)
        return self._env

    def _check_space(self, env) -> None:
        from gymnasium.spaces import Box

        spec = getattr(env, "spec", None)
        limit = getattr(spec, "max_episode_steps", None)
        if limit is not None and self.horizon * self.repeat > limit:
            raise ConfigError(
                f"horizon x repeat = {self.horizon} x {self.repeat} = "
                f"{self.horizon * self.repeat} environment steps exceed the environment's "
                f"time limit of {limit} steps: shorten the horizon or raise max_episode_steps "
                f"(make_kwargs={{'max_episode_steps': ...}})"
            )
        space = env.action_space
        if not isinstance(space, Box):
            raise ConfigError(
                f"the environment's action space must be a gymnasium.spaces.Box, got {space}"
            )
        F = int(np.prod(space.shape))
        if self.action_scale.size not in (1, F):
            raise ConfigError(
                f"action_scale must be a number or have {F} entries, got {self.action_scale.size}"
            )

    def state_of(self, obs) -> np.ndarray:
        """The state (D,) of an observation (before unwrapping)."""
        raw = obs if self.observation_to_state is None else self.observation_to_state(obs)
        return np.asarray(raw, dtype=float).reshape(-1)

    def __call__(self, policy: Callable, seed: int, x0=None) -> tuple[np.ndarray, np.ndarray]:
        """Run one episode; ``policy`` maps the state (D,) to the control (F,).

        Returns:
            ``(states (n+1, D), controls (n, F))`` with ``n = horizon`` unless the
            environment ended the episode early; :class:`UserSystem` adds the
            times ``dt * arange(n + 1)`` and checks the shapes.
        """
        env = self.env
        space = env.action_space
        low = np.asarray(space.low, dtype=float).reshape(-1)
        high = np.asarray(space.high, dtype=float).reshape(-1)
        if self.reset is not None:
            obs = self.reset(env, seed, x0)
        elif x0 is not None:
            raise ConfigError("GymRollout needs reset=(env, seed, x0) -> obs to start at x0")
        else:
            obs, _ = env.reset(seed=int(seed))
        states = [self.state_of(obs)]
        controls: list[np.ndarray] = []
        terminated = truncated = False
        for _ in range(self.horizon):
            u = np.asarray(policy(states[-1].copy()), dtype=float).reshape(-1)
            action = np.clip(self.action_scale * u, low, high)
            for _ in range(self.repeat):
                obs, _, terminated, truncated, _ = env.step(
                    action.astype(space.dtype).reshape(space.shape)
                )
                if terminated or truncated:
                    break
            controls.append(action / self.action_scale)
            states.append(unwrap_angles(self.state_of(obs), states[-1], self.unwrap))
            if terminated or truncated:
                break
        missing = self.horizon - len(controls)
        if terminated and missing and self.on_terminated == "absorbing":
            states += [states[-1]] * missing
            controls += [np.zeros_like(controls[-1])] * missing
        elif terminated and missing and self.on_terminated is None:
            warnings.warn(
                f"the environment terminated the episode after {len(controls)} of "
                f"{self.horizon} control periods; the rollout counts as failed. If a "
                f"termination means the task is done, pass on_terminated='absorbing' to "
                f"GymRollout (on_terminated='failure' silences this warning)",
                RuntimeWarning,
                stacklevel=2,
            )
        return np.array(states), np.array(controls)
