"""Gymnasium environments of the real systems.

=============================  ==========================  =====================
id                             class                       default configuration
=============================  ==========================  =====================
``simpilco/Pendulum-v0``       :class:`PendulumSpringEnv`  ``pendulum``
``simpilco/PendulumSpring-v0`` :class:`PendulumSpringEnv`  ``pendulum-spring/k100``
``simpilco/CartPole-v0``       :class:`CartPoleBandEnv`    ``cartpole``
``simpilco/CartPoleBand-v0``   :class:`CartPoleBandEnv`    ``cartpole-band/k25``
=============================  ==========================  =====================

Pass ``config=`` (a config object or a system name of the same family) to
``gymnasium.make`` to change it, e.g.
``gymnasium.make("simpilco/PendulumSpring-v0", config="pendulum-spring/k500")``.

## Action space
``Box(-u_max, u_max, (1,))``: the torque (N m) or the cart force (N), clipped
to that range and held over one control period ``dt``.

## Observation space
The state (pendulum ``[dphi, phi]``, cart-pole ``[x, dx, dtheta, theta]``)
plus Gaussian measurement noise of std ``noise_std``, exactly what
``System.real_rollout`` observes. The sensor range is twice the episode
limits below; readings are clipped to it.

## Reward
``-c(obs)``, PILCO's saturating tip cost (in [-1, 0]) of the new observation.

## Starting state
A draw from ``N(init_mean, diag(init_std^2))`` with ``self.np_random`` (hanging
down at rest, std 0.1); ``reset(options={"state": x0})`` sets it instead.

## Episode end
Truncated after ``horizon = round(duration / dt)`` steps; terminated when the
true state leaves :attr:`System.state_limits` or an angle passes
``ANGLE_LIMIT`` rad.

## Rendering
``render_mode="rgb_array"`` returns an RGB uint8 array of the true state,
with the spring or the band.

## Version history
v0: first version.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from simpilco.errors import ConfigError
from simpilco.systems.configs import CartPoleBandConfig, PendulumSpringConfig
from simpilco.systems.registry import get_system
from simpilco.systems.render import FrameRenderer
from simpilco.systems.system import System

__all__ = ["ANGLE_LIMIT", "CartPoleBandEnv", "PendulumSpringEnv"]

ANGLE_LIMIT = 100.0
"""|angle| (rad, about 16 turns) past which an episode terminates."""


class _SystemEnv(gym.Env):
    """Shared machinery of the two final environment classes below."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}
    _config_type: type
    _default: str
    _frame_size: tuple[float, float]

    def __init__(self, config: Any = None, render_mode: str | None = None):
        if config is None:
            config = self._default
        if isinstance(config, str):
            system = get_system(config)
            config = system.config
        if not isinstance(config, self._config_type):
            raise ConfigError(
                f"{type(self).__name__} needs a {self._config_type.__name__} or the name of one, "
                f"got {config!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.system = System(f"{type(self).__name__}", config)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / config.dt))}
        limits = self.system.state_limits.copy()
        limits[list(self.system.angle_indices)] = ANGLE_LIMIT
        self._limits = limits
        u = self.system.u_max
        self.action_space = spaces.Box(-u, u, shape=(self.system.control_dim,), dtype=np.float64)
        self.observation_space = spaces.Box(-2.0 * limits, 2.0 * limits, dtype=np.float64)
        self._state: np.ndarray | None = None
        self._steps = 0
        self._renderer: FrameRenderer | None = None

    def _observe(self) -> np.ndarray:
        noise = self.system.config.noise_std * self.np_random.standard_normal(self._state.shape)
        return np.clip(self._state + noise, self.observation_space.low, self.observation_space.high)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and "state" in options:
            state = np.array(options["state"], dtype=float).reshape(-1)
            if state.shape != (self.system.state_dim,):
                raise ConfigError(f"options['state'] must have {self.system.state_dim} entries")
        else:
            state = self.system.sample_initial_state(self.np_random)
        self._state, self._steps = state, 0
        return self._observe(), {"time": 0.0}

    def step(self, action):
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        u = np.clip(
            np.asarray(action, dtype=float).reshape(-1), -self.system.u_max, self.system.u_max
        )
        self._state = self.system.real.step(self._state, u)
        self._steps += 1
        obs = self._observe()
        reward = -float(self.system.cost_of(obs[None])[0])
        s = self._state
        terminated = not bool(np.all(np.isfinite(s)) and np.all(np.abs(s) <= self._limits))
        truncated = self._steps >= self.system.horizon
        return obs, reward, terminated, truncated, {"time": self._steps * self.system.dt}

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self._renderer is None:
            draw = self.system.physics.draw
            self._renderer = FrameRenderer(draw, self.system.config, self._frame_size)
        return self._renderer(self._state)

    def close(self):
        self._renderer = None


class PendulumSpringEnv(_SystemEnv):
    """The real (spring) pendulum; see the module docstring for the spaces.

    Args:
        config: a :class:`PendulumSpringConfig` or a pendulum system name;
            default ``pendulum-spring/k100``.
        render_mode: ``None`` or ``"rgb_array"``.
    """

    _config_type = PendulumSpringConfig
    _default = "pendulum-spring/k100"
    _frame_size = (4.0, 4.0)


class CartPoleBandEnv(_SystemEnv):
    """The real (band) cart-pole; see the module docstring for the spaces.

    Args:
        config: a :class:`CartPoleBandConfig` or a cart-pole system name;
            default ``cartpole-band/k25``.
        render_mode: ``None`` or ``"rgb_array"``.
    """

    _config_type = CartPoleBandConfig
    _default = "cartpole-band/k25"
    _frame_size = (6.0, 2.7)
