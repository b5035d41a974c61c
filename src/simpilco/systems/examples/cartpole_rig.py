"""A cart-pole rig with Coulomb friction and an actuator delay, and the textbook model of it.

**The rig** (NumPy, as a lab's own simulator or driver would be) is the
cart-pole of :mod:`simpilco.systems.cartpole` (cart 0.5 kg, uniform pole
0.5 kg and 0.5 m, ``g = 9.82``) with two effects its model leaves out:

* Coulomb friction on the cart, ``-mu_c sgn(dx_c)`` (smoothed as
  ``mu_c tanh(dx_c / 0.01)`` so the integration is well posed at rest),
  plus viscous friction ``b dx_c``;
* an actuator delay: the force commanded at the start of a control period
  acts only after ``delay`` seconds; until then the previous command acts.

so with ``F(t) = u(t - delay) - b dx_c - mu_c tanh(dx_c / 0.01)`` the
equations of motion are those of the model below with ``F`` for ``u``.
It integrates with ``substeps`` RK4 steps per period (the delay must be a
whole number of them) and adds ``N(0, noise_std^2)`` to every observed
coordinate. A rollout is one swing-up, ``duration`` seconds, starting at
rest hanging down with ``N(0, 0.1^2)`` on every coordinate.

**The model** is the frictionless, delay-free cart-pole in JAX, the same
masses and lengths: the force acts at once and nothing resists the cart.

The task is PILCO's swing-up: the pole's tip ``(x_c + l sin theta,
-l cos theta)`` to upright over ``x_c = 0`` (cost width 0.25 m), a success
when the tip stays within 0.1 m of upright and the cart within 0.2 m of
the middle over the last second.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from simpilco.errors import ConfigError
from simpilco.systems import CostSpec, SuccessSpec, UserSystem
from simpilco.systems import validate as v

M_CART, M_POLE, LENGTH, G = 0.5, 0.5, 0.5, 9.82
"""Cart and pole mass (kg), pole length (m), gravity (m/s^2): known to the model."""

_V_SMOOTH = 0.01
"""Velocity (m/s) below which the smoothed Coulomb friction fades."""


def _accelerations(lib, x, force):
    """``(ddx_c, ddtheta)`` of the cart-pole under a horizontal force on the cart."""
    dtheta, theta = x[2], x[3]
    s, c = lib.sin(theta), lib.cos(theta)
    ddx = (4 * force + 3 * M_POLE * G * s * c + 2 * M_POLE * LENGTH * dtheta**2 * s) / (
        4 * (M_CART + M_POLE) - 3 * M_POLE * c**2
    )
    ddtheta = -3.0 / (2.0 * LENGTH) * (ddx * c + G * s)
    return ddx, ddtheta


def model_derivative(x, u):
    """The simplified model ``dx/dt`` (JAX): no friction, the force acts at once."""
    ddx, ddtheta = _accelerations(jnp, x, u[0])
    return jnp.stack([x[1], ddx, ddtheta, x[2]])


class CartPoleRig:
    """The real system: ``rig(policy, seed) -> (states, controls)`` (module docstring)."""

    def __init__(self, *, dt, horizon, u_max, mu_c, b, delay, substeps, noise_std):
        self.dt, self.horizon, self.u_max = dt, horizon, u_max
        self.mu_c = v.real("mu_c (Coulomb friction, N)", mu_c, ge=0.0)
        self.b = v.real("b (viscous friction, N s/m)", b, ge=0.0)
        self.noise_std = v.real("noise_std", noise_std, ge=0.0)
        self.substeps = substeps
        h = dt / substeps
        delay = v.real("delay (s)", delay, ge=0.0)
        self.delayed_substeps = round(delay / h)
        if abs(self.delayed_substeps * h - delay) > 1e-9 or self.delayed_substeps > substeps:
            raise ConfigError(
                f"delay (s) must be a whole number of {h:g} s sub-steps from 0 to dt = {dt:g}, "
                f"got {delay!r}"
            )

    def _derivative(self, x, command):
        friction = self.b * x[1] + self.mu_c * np.tanh(x[1] / _V_SMOOTH)
        ddx, ddtheta = _accelerations(np, x, command - friction)
        return np.array([x[1], ddx, ddtheta, x[2]])

    def _advance(self, x, command, steps):
        h = self.dt / self.substeps
        for _ in range(steps):
            k1 = self._derivative(x, command)
            k2 = self._derivative(x + 0.5 * h * k1, command)
            k3 = self._derivative(x + 0.5 * h * k2, command)
            k4 = self._derivative(x + h * k3, command)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def __call__(self, policy, seed: int):
        rng = np.random.default_rng(seed)
        x = 0.1 * rng.standard_normal(4)
        observed = [x + self.noise_std * rng.standard_normal(4)]
        controls = []
        previous = 0.0
        for _ in range(self.horizon):
            u = float(np.clip(np.asarray(policy(observed[-1]))[0], -self.u_max, self.u_max))
            x = self._advance(x, previous, self.delayed_substeps)
            x = self._advance(x, u, self.substeps - self.delayed_substeps)
            previous = u
            controls.append([u])
            observed.append(x + self.noise_std * rng.standard_normal(4))
        return np.array(observed), np.array(controls)


def make_system(
    mu_c: float = 1.0,
    b: float = 0.1,
    delay: float = 0.03,
    u_max: float = 10.0,
    duration: float = 4.0,
    noise_std: float = 0.01,
) -> UserSystem:
    """The rig with Coulomb friction ``mu_c`` (N), viscous ``b`` (N s/m) and ``delay`` (s)."""
    dt, substeps = 0.1, 20
    horizon = round(duration / dt)
    tip = np.array([[1.0, 0.0, 0.0, 0.0, LENGTH, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, -LENGTH]])
    return UserSystem(
        name="cartpole-rig",
        dt=dt,
        horizon=horizon,
        u_max=u_max,
        init_mean=(0.0, 0.0, 0.0, 0.0),
        init_std=0.1,
        angle_indices=(3,),
        state_names=("x [m]", "dx [m/s]", "dtheta [rad/s]", "theta [rad]"),
        control_names=("force [N]",),
        cost=CostSpec(tip, np.array([0.0, LENGTH]), 0.25, (3,)),
        success=SuccessSpec(radius=0.1, window=1.0, cart_limit=0.2, cart_index=0),
        derivative=model_derivative,
        substeps=10,
        goal_state=(0.0, 0.0, 0.0, np.pi),
        rollout=CartPoleRig(
            dt=dt,
            horizon=horizon,
            u_max=u_max,
            mu_c=mu_c,
            b=b,
            delay=delay,
            substeps=substeps,
            noise_std=noise_std,
        ),
    )
