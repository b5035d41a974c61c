"""Learn the swing-up of Gymnasium's own ``Pendulum-v1`` with a simplified model you write.

Run it with::

    simpilco learn --system examples/gym_pendulum.py:make_system --learner residual --seed 0

(1, 1 and 2 real rollouts to success for seeds 0, 1, 2 at version 0.9.16; ``--learner
difference`` does not learn this task, see ``docs/tutorial.md``.)

**The real system** is ``gymnasium.make("Pendulum-v1")``, untouched: a rod
(m = 1 kg, l = 1 m, g = 10 m/s^2) with torque limit 2 N m, integrated by
semi-implicit Euler with step 0.05 s and its speed clipped to 8 rad/s,
angle ``theta = 0`` upright, observation ``[cos theta, sin theta, dtheta]``.
simpilco only *runs* it: one control period is two Gymnasium steps
(dt = 0.1 s), a rollout is 5 s. Gymnasium starts an episode at a uniformly
random angle; the swing-up task starts hanging down, so ``reset`` puts the
rod at ``theta = pi + N(0, 0.1^2)``, ``dtheta ~ N(0, 0.1^2)`` (the only
place that touches the environment's internals).

**The state** is simpilco's pendulum convention ``x = [dphi, phi]`` with
``phi = theta + pi`` (0 hanging down, pi upright), read from the
observation as ``phi = atan2(-sin theta, -cos theta)`` and unwrapped over
the episode (:class:`~simpilco.systems.gym_adapter.GymRollout`).

**The simplified model** is what a user would write from a textbook: a
frictionless uniform rod, ``J ddphi = u - (m g l / 2) sin phi`` with
``J = m l^2 / 3``, integrated with RK4, no speed limit, and slightly wrong
parameters: ``mass = 1.1`` kg and ``g = 9.81`` m/s^2 by default (change
them with ``--set mass=1.0``).

**The cost** is the tip ``(l sin phi, -l cos phi)`` against the upright
tip ``(0, l)`` with width 0.5 m; success is the tip within 0.1 m of upright
over the last second.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from simpilco.sincos import sincos
from simpilco.systems import CostSpec, SuccessSpec, UserSystem
from simpilco.systems.gym_adapter import GymRollout

LENGTH = 1.0
"""Rod length (m), known exactly (it sets the cost)."""


def observation_to_state(obs) -> np.ndarray:
    """``[cos theta, sin theta, dtheta]`` -> ``[dphi, phi]``, ``phi = theta + pi`` in (-pi, pi]."""
    cos_t, sin_t, dtheta = (float(v) for v in obs)
    return np.array([dtheta, np.arctan2(-sin_t, -cos_t)])


def hanging_down(env, seed: int, x0=None):
    """Reset, then start near hanging down at rest (or at ``x0 = [dphi, phi]``)."""
    env.reset(seed=seed)
    if x0 is None:
        rng = np.random.default_rng(seed)
        x0 = 0.1 * rng.standard_normal(2)
    theta, dtheta = float(x0[1]) + np.pi, float(x0[0])
    env.unwrapped.state = np.array([theta, dtheta])
    return np.array([np.cos(theta), np.sin(theta), dtheta], dtype=np.float32)


def make_system(mass: float = 1.1, g: float = 9.81, duration: float = 5.0) -> UserSystem:
    """Pendulum-v1 as the real system, a frictionless rod of ``mass`` under ``g`` as the model."""
    dt = 0.1
    horizon = round(duration / dt)
    inertia = mass * LENGTH**2 / 3.0

    def derivative(x, u):
        dphi, phi = x[0], x[1]
        ddphi = (u[0] - 0.5 * mass * g * LENGTH * sincos(phi)[0]) / inertia
        return jnp.stack([ddphi, dphi])

    tip = np.array([[0.0, 0.0, LENGTH, 0.0], [0.0, 0.0, 0.0, -LENGTH]])
    return UserSystem(
        name="gym/Pendulum-v1",
        dt=dt,
        horizon=horizon,
        u_max=2.0,
        init_mean=(0.0, 0.0),
        init_std=0.1,
        angle_indices=(1,),
        state_names=("dphi [rad/s]", "phi [rad]"),
        control_names=("torque [N m]",),
        cost=CostSpec(tip, np.array([0.0, LENGTH]), 0.5, (1,)),
        success=SuccessSpec(radius=0.1, window=1.0),
        derivative=derivative,
        goal_state=(0.0, np.pi),
        rollout=GymRollout(
            "Pendulum-v1",
            horizon=horizon,
            observation_to_state=observation_to_state,
            repeat=2,
            unwrap=(1,),
            reset=hanging_down,
            make_kwargs={"max_episode_steps": 2 * horizon},
        ),
    )
