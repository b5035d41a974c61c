"""Rod pendulum with an optional spring above the pivot (thesis §4.1).

State ``x = [dphi, phi]`` (rad/s, rad), ``phi = 0`` hanging down, target the
inverted position ``phi = pi``; control ``u`` = torque at the pivot (N m).
A uniform rod of mass m and length l has inertia ``J = m l^2/4 + I`` about the
pivot, ``I = m l^2 / 12`` about its midpoint:

.. math::

    J \\ddot\\phi + \\tfrac12 m g l \\sin\\phi = u - b\\dot\\phi + \\tau_s(\\phi).

The spring hangs vertically above the pivot with its free end (a plate) at
height ``l cos(delta)``. While the tip ``(l sin phi, -l cos phi)`` is above the
plate, the spring is compressed by ``c = max(0, l(-cos phi - cos delta))`` and
pushes the tip straight down with force ``k c``; its torque and potential are

.. math::

    \\tau_s = -k\\, c\\, l \\sin\\phi, \\qquad V_s = \\tfrac12 k c^2,

so ``tau_s = -dV_s/dphi``. Both vanish outside contact; at ``phi = pi`` the
torque is zero (the inverted position stays an equilibrium) but it pushes
away from upright everywhere else in contact. Total energy

.. math::

    E = \\tfrac12 J \\dot\\phi^2 - \\tfrac12 m g l \\cos\\phi + \\tfrac12 k c^2,

and ``dE/dt = u dphi - b dphi^2``. With ``k = 0`` this is PILCO's pendulum.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.sincos import sincos
from simpilco.systems.configs import PendulumSpringConfig
from simpilco.systems.render import draw_pendulum
from simpilco.systems.spec import CostSpec, Physics, SuccessSpec

__all__ = [
    "PENDULUM",
    "PendulumParams",
    "derivative",
    "energy",
    "spring_compression",
    "spring_force",
    "spring_torque",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PendulumParams:
    """The physical parameters that :func:`derivative` and :func:`energy` read.

    A JAX pytree whose leaves are the numbers, so the dynamics can be jitted
    with the parameters traced and differentiated with respect to them.
    The fields are those of :class:`PendulumSpringConfig` of the same name.
    """

    m: float
    l: float
    b: float
    g: float
    k: float
    delta: float


def params(cfg: PendulumSpringConfig) -> PendulumParams:
    """The :class:`PendulumParams` of a configuration."""
    return PendulumParams(m=cfg.m, l=cfg.l, b=cfg.b, g=cfg.g, k=cfg.k, delta=cfg.delta)


def _compression(cos_phi, p: PendulumParams) -> jax.Array:
    """:func:`spring_compression` from ``cos(phi)``."""
    return jnp.maximum(0.0, p.l * (-cos_phi - jnp.cos(p.delta)))


def spring_compression(phi, p: PendulumParams) -> jax.Array:
    """Compression ``c = max(0, l(-cos phi - cos delta))`` (m) of the spring."""
    return _compression(sincos(phi)[1], p)


def _force(cos_phi, p: PendulumParams) -> jax.Array:
    """:func:`spring_force` from ``cos(phi)``."""
    return -p.k * _compression(cos_phi, p)


def spring_force(phi, p: PendulumParams) -> jax.Array:
    """Vertical force (N) of the spring on the tip: ``-k c`` (down), 0 out of contact."""
    return _force(sincos(phi)[1], p)


def _torque(sin_phi, cos_phi, p: PendulumParams) -> jax.Array:
    """:func:`spring_torque` from ``sin(phi)`` and ``cos(phi)`` (the derivative has both)."""
    return _force(cos_phi, p) * p.l * sin_phi


def spring_torque(phi, p: PendulumParams) -> jax.Array:
    """Torque (N m) of the spring about the pivot: ``-k c l sin(phi)``."""
    return _torque(*sincos(phi), p)


def derivative(x: jax.Array, u: jax.Array, p: PendulumParams) -> jax.Array:
    """``d/dt [dphi, phi]`` for state x (2,) and torque u (1,):
    ``ddphi = (u - b dphi - m g l sin(phi) / 2 + tau_s) / (m l^2 / 3)``."""
    dphi, phi = x[0], x[1]
    s, c = sincos(phi)
    inertia = p.m * p.l**2 / 3.0
    gravity = 0.5 * p.m * p.g * p.l * s
    ddphi = (u[0] - p.b * dphi - gravity + _torque(s, c, p)) / inertia
    return jnp.stack([ddphi, dphi])


def energy(x, p: PendulumParams) -> jax.Array:
    """Total energy (J) of states (..., 2), spring potential ``k c^2 / 2`` included."""
    x = jnp.asarray(x)
    dphi, phi = x[..., 0], x[..., 1]
    kinetic = 0.5 * (p.m * p.l**2 / 3.0) * dphi**2
    potential = -0.5 * p.m * p.g * p.l * jnp.cos(phi)
    return kinetic + potential + 0.5 * p.k * spring_compression(phi, p) ** 2


def swing(x: np.ndarray, cfg: PendulumSpringConfig, gain: float = 3.0) -> float:
    """Energy-control swing-up: ``u = clip(gain (E* - E) v, ±u_max)``.

    ``E = J dphi^2/2 - m g l cos(phi)/2`` is the spring-free energy, ``E*`` that
    of the rod at rest upright, ``v = sign(dphi) max(|dphi|, 1 rad/s)``: the
    torque pumps energy in along the motion and fades as ``E`` nears ``E*``
    (a heuristic for demonstrations, not a learned policy).
    """
    top = 0.5 * cfg.m * cfg.g * cfg.l
    e = 0.5 * (cfg.m * cfg.l**2 / 3.0) * x[0] ** 2 - top * np.cos(x[1])
    v = np.copysign(max(abs(x[0]), 1.0), x[0])
    return float(np.clip(gain * (top - e) * v, -cfg.u_max, cfg.u_max))


def cost(cfg: PendulumSpringConfig) -> CostSpec:
    """Tip ``(l sin phi, -l cos phi)`` against the target ``(0, l)``, width 0.5 m."""
    tip = np.array([[0.0, 0.0, cfg.l, 0.0], [0.0, 0.0, 0.0, -cfg.l]])
    return CostSpec(tip, np.array([0.0, cfg.l]), 0.5, (1,))


PENDULUM = Physics(
    family=PendulumSpringConfig.family,
    state_names=("dphi [rad/s]", "phi [rad]"),
    control_names=("torque [N m]",),
    angle_indices=(1,),
    state_limits=(100.0, np.inf),
    params=params,
    derivative=derivative,
    energy=energy,
    cost=cost,
    success=SuccessSpec(radius=0.1, window=1.0),
    draw=draw_pendulum,
    swing=swing,
    scale_parameters=("m", "l"),
)
"""The pendulum family. |dphi| beyond 100 rad/s (16 turns a second) is out of bounds:
uniformly random controls, as in PILCO's first rollouts, stay below 35 rad/s."""
