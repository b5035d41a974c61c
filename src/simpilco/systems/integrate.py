"""Fixed-step RK4 integration of one control period with a zero-order hold.

For an ODE ``dx/dt = f(x, u)`` and a control ``u`` held constant over the
period ``dt``, :func:`rk4_hold_step` takes ``substeps`` classical Runge-Kutta
steps of size ``h = dt / substeps``:

.. math::

    k_1 = f(x, u),\\quad k_2 = f(x + h k_1/2, u),\\quad
    k_3 = f(x + h k_2/2, u),\\quad k_4 = f(x + h k_3, u),

    x \\leftarrow x + \\tfrac{h}{6}(k_1 + 2 k_2 + 2 k_3 + k_4).

The control is first clipped to ``[-u_max, u_max]``. Everything is plain
JAX, so the step can be jitted, vmapped and differentiated (the sub-step
loop is a ``lax.fori_loop`` with a static trip count, which reverse-mode
autodiff supports).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

import simpilco._x64  # noqa: F401  (float64 before any array)

__all__ = [
    "Derivative",
    "Force",
    "no_force",
    "rk4_hold_step",
    "jit_rk4_hold_step",
    "open_loop_trajectory",
]

Derivative = Callable[[jax.Array, jax.Array, Any], jax.Array]
"""``f(x (D,), u (F,), params) -> dx/dt (D,)``; ``params`` is a pytree of the physical
parameters (a :class:`~simpilco.systems.pendulum.PendulumParams`, say)."""

Force = Callable[[jax.Array, jax.Array], jax.Array]
"""``force(x (D,), u (F,)) -> (F,)``: added to the control (``simplified_step_forced``)."""


def no_force(x: jax.Array, u: jax.Array) -> jax.Array:
    """The zero :data:`Force`."""
    return jnp.zeros_like(u)


def rk4_hold_step(
    derivative: Derivative,
    x: jax.Array,
    u: jax.Array,
    params: Any,
    dt: float,
    u_max: float,
    substeps: int,
) -> jax.Array:
    """Advance ``x`` (D,) by one control period holding ``clip(u, ±u_max)`` (F,)."""
    x = jnp.asarray(x)
    u = jnp.clip(jnp.reshape(jnp.asarray(u, dtype=x.dtype), (-1,)), -u_max, u_max)
    h = dt / substeps

    def body(_, xi):
        k1 = derivative(xi, u, params)
        k2 = derivative(xi + 0.5 * h * k1, u, params)
        k3 = derivative(xi + 0.5 * h * k2, u, params)
        k4 = derivative(xi + h * k3, u, params)
        return xi + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return jax.lax.fori_loop(0, substeps, body, x)


jit_rk4_hold_step = jax.jit(rk4_hold_step, static_argnames=("derivative", "substeps"))
""":func:`rk4_hold_step` compiled once per (derivative, substeps, shapes).

The physical parameters, ``dt`` and ``u_max`` are traced arguments, so
changing a stiffness or a control period does not recompile.
"""


def open_loop_trajectory(step, x0: jax.Array, controls: jax.Array) -> jax.Array:
    """States ``(H+1, D)`` of ``x_{t+1} = step(x_t, u_t)`` from ``x0`` under ``controls`` (H, F)."""

    def body(x, u):
        nxt = step(x, u)
        return nxt, nxt

    x0 = jnp.asarray(x0, dtype=float)
    _, xs = jax.lax.scan(body, x0, jnp.asarray(controls, dtype=float))
    return jnp.concatenate([x0[None], xs], axis=0)
