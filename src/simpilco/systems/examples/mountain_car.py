"""Gymnasium's ``MountainCarContinuous-v0``, which ends the episode at the goal, and a model of it.

**The real system** is ``gymnasium.make("MountainCarContinuous-v0")``,
untouched: a car on the curve ``y = sin(3 p)`` pushed by ``a in [-1, 1]``,

.. math::  v_{k+1} = \\mathrm{clip}(v_k + 0.0015\\, a - 0.0025 \\cos 3 p_k, \\pm 0.07), \\qquad
           p_{k+1} = \\mathrm{clip}(p_k + v_{k+1}, -1.2, 0.6)

(the velocity is zeroed against the left wall), starting at rest with
``p ~ U(-0.6, -0.4)``. Gymnasium *terminates* the episode once
``p >= 0.45`` with ``v >= 0``: the car is at the goal. Here that is
declared absorbing (``on_terminated="absorbing"``): the goal state is held
for the rest of the rollout, which then counts as what it is.

**The state** is the observation ``[p, v]`` as it comes, of very different
scales (``p`` of order 1, ``v`` of order 0.05); time is counted in
environment steps (``time_unit="steps"``), a control period being
``repeat = 5`` of them.

**The model** is the same equations with a wrong hill coefficient
(``hill = 0.002`` by default, real 0.0025: the hill pulls harder than the
model thinks) and the same absorbing goal, stepped ``repeat`` times per
period in JAX.

The cost is PILCO's saturating cost on the position against 0.5 (width
0.4); a success is the car within 0.1 of 0.5 over the last 25 steps.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from simpilco.systems import CostSpec, SuccessSpec, UserSystem
from simpilco.systems import validate as v
from simpilco.systems.gym_adapter import GymRollout

POWER, SPEED_LIMIT, LEFT, RIGHT, GOAL = 0.0015, 0.07, -1.2, 0.6, 0.45
"""The environment's force gain, speed limit, track ends and goal position."""

REPEAT = 5
"""Environment steps per control period."""


def model_step(hill: float):
    """The simplified model: ``REPEAT`` environment steps with hill coefficient ``hill``."""

    def one(x, a):
        p, v = x[0], x[1]
        at_goal = (p >= GOAL) & (v >= 0)
        v_next = jnp.clip(v + POWER * a - hill * jnp.cos(3 * p), -SPEED_LIMIT, SPEED_LIMIT)
        p_next = jnp.clip(p + v_next, LEFT, RIGHT)
        v_next = jnp.where((p_next <= LEFT) & (v_next < 0), 0.0, v_next)
        return jnp.where(at_goal, x, jnp.stack([p_next, v_next]))

    def step(x, u):
        for _ in range(REPEAT):
            x = one(x, u[0])
        return x

    return step


def make_system(hill: float = 0.002, horizon: int = 40) -> UserSystem:
    """MountainCarContinuous-v0 as the real system, a model with hill coefficient ``hill``."""
    hill = v.real("hill (the model's hill coefficient)", hill, ge=0.0)
    horizon = v.integer("horizon (control periods per rollout)", horizon, ge=1)
    return UserSystem(
        name="gym/MountainCarContinuous-v0",
        dt=float(REPEAT),
        time_unit="steps",
        horizon=horizon,
        u_max=1.0,
        init_mean=(-0.5, 0.0),
        init_std=(0.058, 0.001),
        state_names=("position", "velocity"),
        control_names=("push",),
        cost=CostSpec(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([0.5, 0.0]), 0.4, ()),
        success=SuccessSpec(radius=0.1, window=25.0),
        step=model_step(hill),
        rollout=GymRollout(
            "MountainCarContinuous-v0",
            horizon=horizon,
            repeat=REPEAT,
            on_terminated="absorbing",
            make_kwargs={"max_episode_steps": REPEAT * horizon},
        ),
    )
