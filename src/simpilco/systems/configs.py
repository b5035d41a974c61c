"""The configurations of the built-in systems: every physical and task parameter, validated.

Plain frozen dataclasses with no JAX in them, so that listing the named
systems (``simpilco systems``) starts in well under a second; the physics
that reads them lives in :mod:`~simpilco.systems.pendulum` and
:mod:`~simpilco.systems.cartpole`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from simpilco.systems import validate as v

__all__ = ["CartPoleBandConfig", "Config", "PendulumSpringConfig"]


class _Timing:
    """What both configurations derive from their ``duration`` and ``dt`` fields."""

    duration: float
    dt: float

    @property
    def horizon(self) -> int:
        """Control periods per rollout, ``round(duration / dt)``."""
        return round(self.duration / self.dt)


@dataclass(frozen=True)
class PendulumSpringConfig(_Timing):
    """Every parameter of the (spring) pendulum. Defaults: PILCO's pendulum, no spring.

    Attributes:
        m: rod mass (kg), > 0.
        l: rod length (m), > 0.
        b: viscous friction at the pivot (N m s), >= 0.
        g: gravitational acceleration (m/s^2), >= 0.
        k: spring stiffness (N/m), >= 0; 0 removes the spring.
        delta: contact angle (rad) from upright, 0 < delta < pi: the spring's
            free end is at height ``l cos(delta)``.
        dt: control period (s), > 0.
        duration: rollout length T (s), >= dt; ``horizon = round(T / dt)``.
        u_max: torque limit (N m), > 0; controls are clipped to ``±u_max``.
        init_mean: mean of the initial state ``[dphi, phi]``.
        init_std: standard deviation of the initial state (a number or one
            per coordinate), >= 0; the initial covariance is diagonal.
        noise_std: standard deviation of the measurement noise added to every
            observed state coordinate, >= 0.
        substeps: RK4 sub-steps per control period, integer >= 1.
    """

    m: float = 1.0
    l: float = 1.0
    b: float = 0.01
    g: float = 9.82
    k: float = 0.0
    delta: float = 0.3
    dt: float = 0.1
    duration: float = 4.0
    u_max: float = 2.5
    init_mean: tuple[float, ...] = (0.0, 0.0)
    init_std: float | tuple[float, ...] = 0.1
    noise_std: float = 0.01
    substeps: int = 10

    PHYSICAL_FIELDS: ClassVar[tuple[str, ...]] = ("m", "l", "b", "g", "delta")
    """Fields a simplified model may get wrong (:attr:`System.model_error`)."""
    family: ClassVar[str] = "pendulum-spring"
    """The physics family's name, which its :class:`~simpilco.systems.spec.Physics` takes."""

    def __post_init__(self) -> None:
        v.check_real(self, "m", "mass m", gt=0.0)
        v.check_real(self, "l", "length l", gt=0.0)
        v.check_real(self, "b", "friction b", ge=0.0)
        v.check_real(self, "g", "gravity g", ge=0.0)
        v.check_real(self, "delta", "spring contact angle delta", gt=0.0, lt=float(np.pi))
        v.check_common(self, dim=2)


@dataclass(frozen=True)
class CartPoleBandConfig(_Timing):
    """Every parameter of the (band) cart-pole. Defaults: PILCO's cart-pole, no band.

    Attributes:
        m_cart: cart mass M (kg), > 0.
        m_pole: pole mass m (kg), > 0.
        l: pole length (m), > 0; the pole is a uniform rod.
        b: viscous friction of the cart (N s/m), >= 0.
        g: gravitational acceleration (m/s^2), >= 0.
        k: band stiffness (N/m), >= 0; 0 removes the band.
        dt: control period (s), > 0.
        duration: rollout length T (s), >= dt; ``horizon = round(T / dt)``.
        u_max: force limit (N), > 0; controls are clipped to ``±u_max``.
        init_mean: mean of the initial state ``[x_c, dx_c, dtheta, theta]``.
        init_std: standard deviation of the initial state (a number or one
            per coordinate), >= 0; the initial covariance is diagonal.
        noise_std: standard deviation of the measurement noise added to every
            observed state coordinate, >= 0.
        substeps: RK4 sub-steps per control period, integer >= 1.
    """

    m_cart: float = 0.5
    m_pole: float = 0.5
    l: float = 0.5
    b: float = 0.1
    g: float = 9.82
    k: float = 0.0
    dt: float = 0.1
    duration: float = 4.0
    u_max: float = 10.0
    init_mean: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    init_std: float | tuple[float, ...] = 0.1
    noise_std: float = 0.01
    substeps: int = 10

    PHYSICAL_FIELDS: ClassVar[tuple[str, ...]] = ("m_cart", "m_pole", "l", "b", "g")
    """Fields a simplified model may get wrong (:attr:`System.model_error`)."""
    family: ClassVar[str] = "cartpole-band"
    """The physics family's name, which its :class:`~simpilco.systems.spec.Physics` takes."""

    def __post_init__(self) -> None:
        v.check_real(self, "m_cart", "cart mass m_cart", gt=0.0)
        v.check_real(self, "m_pole", "pole mass m_pole", gt=0.0)
        v.check_real(self, "l", "pole length l", gt=0.0)
        v.check_real(self, "b", "friction b", ge=0.0)
        v.check_real(self, "g", "gravity g", ge=0.0)
        v.check_common(self, dim=4)


Config = PendulumSpringConfig | CartPoleBandConfig
"""The configuration of a built-in system."""
