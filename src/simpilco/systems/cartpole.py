"""PILCO's cart-pole with an optional elastic band on the cart (thesis §4.2).

State ``x = [x_c, dx_c, dtheta, theta]`` (m, m/s, rad/s, rad), ``theta = 0``
hanging down, target the pole upright (``theta = pi``) over ``x_c = 0``;
control ``u`` = horizontal force on the cart (N). Cart mass M, pole a uniform
rod of mass m and length l (centre of mass at l/2, inertia ``m l^2/12`` about
it), viscous friction b on the cart, and a band from the middle of the track to
the cart pulling with ``-k x_c``. With generalised force ``F = u - b dx_c - k x_c``
the Lagrangian

.. math::

    L = \\tfrac12 (M+m)\\dot x^2 + \\tfrac12 m l \\dot x\\dot\\theta\\cos\\theta
        + \\tfrac16 m l^2\\dot\\theta^2 + \\tfrac12 m g l\\cos\\theta - \\tfrac12 k x^2

gives (eliminating ``theta''`` from the cart equation)

.. math::

    \\ddot x = \\frac{4F + 3 m g \\sin\\theta\\cos\\theta + 2 m l\\dot\\theta^2\\sin\\theta}
                    {4(M+m) - 3 m\\cos^2\\theta}, \\qquad
    \\ddot\\theta = -\\frac{3}{2l}\\big(\\ddot x\\cos\\theta + g\\sin\\theta\\big),

which with ``k = 0`` are the equations of PILCO's cart-pole. The band acts
exactly like an extra force ``-k x_c`` on the cart. A positive force makes
the pole lag: ``theta'' < 0`` at rest, so the tip ``(x_c + l sin theta,
-l cos theta)`` falls behind the cart. Total energy

.. math::

    E = \\tfrac12 (M+m)\\dot x^2 + \\tfrac12 m l \\dot x\\dot\\theta\\cos\\theta
        + \\tfrac16 m l^2\\dot\\theta^2 - \\tfrac12 m g l\\cos\\theta + \\tfrac12 k x^2,

with ``dE/dt = u dx_c - b dx_c^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.sincos import sincos
from simpilco.systems.configs import CartPoleBandConfig
from simpilco.systems.render import draw_cartpole
from simpilco.systems.spec import CostSpec, Physics, SuccessSpec

__all__ = [
    "CARTPOLE",
    "CartPoleParams",
    "band_force",
    "derivative",
    "energy",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CartPoleParams:
    """The physical parameters that :func:`derivative` and :func:`energy` read.

    A JAX pytree whose leaves are the numbers, so the dynamics can be jitted
    with the parameters traced and differentiated with respect to them.
    The fields are those of :class:`CartPoleBandConfig` of the same name
    (``m_cart`` is M, ``m_pole`` is m in the equations above).
    """

    m_cart: float
    m_pole: float
    l: float
    b: float
    g: float
    k: float


def params(cfg: CartPoleBandConfig) -> CartPoleParams:
    """The :class:`CartPoleParams` of a configuration."""
    return CartPoleParams(m_cart=cfg.m_cart, m_pole=cfg.m_pole, l=cfg.l, b=cfg.b, g=cfg.g, k=cfg.k)


def band_force(x_cart, p: CartPoleParams) -> jax.Array:
    """Horizontal force (N) of the band on the cart: ``-k x_c``."""
    return -p.k * x_cart


def derivative(x: jax.Array, u: jax.Array, p: CartPoleParams) -> jax.Array:
    """``d/dt [x_c, dx_c, dtheta, theta]`` for state x (4,) and force u (1,)
    (the equations of the module docstring, ``F = u - b dx_c - k x_c``)."""
    xc, dxc, dth, th = x[0], x[1], x[2], x[3]
    M, m, l, g = p.m_cart, p.m_pole, p.l, p.g
    s, c = sincos(th)
    force = u[0] - p.b * dxc + band_force(xc, p)
    ddx = (4.0 * force + 3.0 * m * g * s * c + 2.0 * m * l * dth**2 * s) / (
        4.0 * (M + m) - 3.0 * m * c**2
    )
    ddth = -1.5 * (ddx * c + g * s) / l
    return jnp.stack([dxc, ddx, ddth, dth])


def energy(x, p: CartPoleParams) -> jax.Array:
    """Total energy (J) of states (..., 4), band potential ``k x_c^2 / 2`` included."""
    x = jnp.asarray(x)
    xc, dxc, dth, th = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    M, m, l = p.m_cart, p.m_pole, p.l
    kinetic = (
        0.5 * (M + m) * dxc**2 + 0.5 * m * l * dxc * dth * jnp.cos(th) + m * l**2 * dth**2 / 6.0
    )
    potential = -0.5 * m * p.g * l * jnp.cos(th) + 0.5 * p.k * xc**2
    return kinetic + potential


def swing(x: np.ndarray, cfg: CartPoleBandConfig, gain: float = 3.0) -> float:
    """Energy-control swing-up: ``u = -clip(gain (E* - E) v, ±u_max)``.

    ``E = m l^2 dtheta^2/6 - m g l cos(theta)/2`` is the pole's energy, ``E*``
    that of the pole at rest upright, ``v = sign(w) max(|w|, 1)`` with
    ``w = dtheta cos(theta)``: accelerating the cart against ``w`` raises ``E``
    (a heuristic for demonstrations, not a learned policy).
    """
    top = 0.5 * cfg.m_pole * cfg.g * cfg.l
    e = cfg.m_pole * cfg.l**2 * x[2] ** 2 / 6.0 - top * np.cos(x[3])
    w = x[2] * np.cos(x[3])
    v = np.copysign(max(abs(w), 1.0), w)
    return float(-np.clip(gain * (top - e) * v, -cfg.u_max, cfg.u_max))


def cost(cfg: CartPoleBandConfig) -> CostSpec:
    """Tip ``(x_c + l sin theta, -l cos theta)`` against ``(0, l)``, width 0.25 m."""
    tip = np.array([[1.0, 0, 0, 0, cfg.l, 0], [0, 0, 0, 0, 0, -cfg.l]])
    return CostSpec(tip, np.array([0.0, cfg.l]), 0.25, (3,))


CARTPOLE = Physics(
    family=CartPoleBandConfig.family,
    state_names=("x [m]", "dx [m/s]", "dtheta [rad/s]", "theta [rad]"),
    control_names=("force [N]",),
    angle_indices=(3,),
    state_limits=(50.0, 50.0, 100.0, np.inf),
    params=params,
    derivative=derivative,
    energy=energy,
    cost=cost,
    success=SuccessSpec(radius=0.1, window=1.0, cart_limit=0.2, cart_index=0),
    draw=draw_cartpole,
    swing=swing,
    scale_parameters=("m_cart", "m_pole", "l"),
)
"""The cart-pole family: out of bounds past |x_c| 50 m, |dx_c| 50 m/s, |dtheta| 100 rad/s.

The model has no track ends, and uniformly random controls (PILCO's first
rollouts) drive the band-free cart up to about 20 m and the pole up to about
45 rad/s within 4 s, so the limits only catch a run that has truly run away."""
