"""Simplified models: pure JAX maps of one control period.

Both kinds clip the control to ``[-u_max, u_max]`` and hold it over the
period, and both answer :class:`~simpilco.systems.protocols.SimplifiedModel`.

* :class:`RK4Model`: a continuous-time model ``dx/dt = g(x, u; params)``
  integrated with ``substeps`` classical RK4 steps
  (:func:`~simpilco.systems.integrate.rk4_hold_step`). A force enters as
  ``g(x, u + force(x, u); params)``, evaluated at every stage from the
  stage's state, so a state-dependent force (a band's ``-k x_c``) acts as
  it does in continuous time. The control is clipped, the force is not.
* :class:`DiscreteModel`: a map ``x_{t+1} = s(x_t, u_t)`` given outright; it
  has no stages, so a force is evaluated once at ``(x_t, u_t)`` and held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.systems.integrate import Derivative, Force, no_force, rk4_hold_step

__all__ = ["DiscreteModel", "RK4Model"]


def _clipped(x: jax.Array, u: jax.Array, u_max: float) -> tuple[jax.Array, jax.Array]:
    """``x`` as floats, ``u`` as an (F,) vector clipped to ``±u_max``."""
    x = jnp.asarray(x, dtype=float)
    u = jnp.clip(jnp.reshape(jnp.asarray(u, dtype=x.dtype), (-1,)), -u_max, u_max)
    return x, u


@dataclass(frozen=True, eq=False)
class RK4Model:
    """``substeps`` RK4 steps of ``derivative(x, u, params)`` over one period ``dt``.

    Attributes:
        derivative: ``(x (D,), u (F,), params) -> dx/dt (D,)`` in JAX.
        params: the pytree of parameters handed to ``derivative``.
        dt: control period (s).
        u_max: control limit.
        substeps: RK4 steps per period.
    """

    derivative: Derivative
    params: Any
    dt: float
    u_max: float
    substeps: int

    def step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """One period from ``x`` (D,) under ``u`` (F,) or scalar."""
        return self.step_forced(x, u, no_force)

    def step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """One period of ``dx/dt = g(x, clip(u) + force(x, clip(u)))``."""
        x, u = _clipped(x, u, self.u_max)
        derivative = self.derivative

        def forced(xi, ui, params):
            return derivative(xi, ui + force(xi, ui), params)

        return rk4_hold_step(forced, x, u, self.params, self.dt, jnp.inf, self.substeps)


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """``x_{t+1} = next_state(x_t, clip(u_t))``, given in discrete time.

    Attributes:
        next_state: ``(x (D,), u (F,)) -> x_next (D,)`` in JAX.
        u_max: control limit.
    """

    next_state: Callable[[jax.Array, jax.Array], jax.Array]
    u_max: float

    def step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """One period from ``x`` (D,) under ``u`` (F,) or scalar."""
        return self.step_forced(x, u, no_force)

    def step_forced(self, x: jax.Array, u: jax.Array, force: Force) -> jax.Array:
        """``next_state(x, u + force(x, u))`` with ``u`` clipped (the force held)."""
        x, u = _clipped(x, u, self.u_max)
        return jnp.asarray(self.next_state(x, u + force(x, u)), dtype=x.dtype)
