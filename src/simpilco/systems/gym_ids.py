"""The Gymnasium ids of simpilco's environments, registered without loading them.

The entry points are strings, so registering (done when :mod:`simpilco.systems`
is imported) loads neither the environments of
:mod:`~simpilco.systems.gym_envs` nor JAX; ``gymnasium.make`` imports them.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, tuple[str, str]] = {
    "simpilco/Pendulum-v0": ("PendulumSpringEnv", "pendulum"),
    "simpilco/PendulumSpring-v0": ("PendulumSpringEnv", "pendulum-spring/k100"),
    "simpilco/CartPole-v0": ("CartPoleBandEnv", "cartpole"),
    "simpilco/CartPoleBand-v0": ("CartPoleBandEnv", "cartpole-band/k25"),
}
"""Registered id -> (class name, default named configuration)."""


def register_envs() -> None:
    """Register the ids of :data:`ENV_IDS` with Gymnasium (once; later calls do nothing)."""
    for env_id, (cls, default) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=f"simpilco.systems.gym_envs:{cls}",
                kwargs={"config": default},
            )
