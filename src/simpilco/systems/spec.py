"""Data records that describe a system family: cost, success test, physics.

The saturating cost of PILCO acts on the tip of the pole or pendulum. The
tip is a *linear* function of the augmented state
``z = [x, sin(x[angle_indices]), cos(x[angle_indices])]``, which is what lets
the propagation engine compute the expected cost in closed form:

.. math::

    p = M z, \\qquad c(x) = 1 - \\exp\\Big(-\\frac{\\lVert p - p^\\ast\\rVert^2}{2 w^2}\\Big),

with ``M = tip_matrix`` (2, D + 2A), ``p* = target`` and ``w = width``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from simpilco.systems.integrate import Derivative

__all__ = ["CostSpec", "Physics", "SuccessSpec", "augment"]


def augment(states: np.ndarray, angle_indices: tuple[int, ...]) -> np.ndarray:
    """Return ``[x, sin(x_a), cos(x_a)]`` for states of shape (..., D): (..., D + 2A)."""
    x = np.asarray(states, dtype=float)
    a = x[..., list(angle_indices)]
    return np.concatenate([x, np.sin(a), np.cos(a)], axis=-1)


@dataclass(frozen=True, eq=False)
class CostSpec:
    """PILCO's saturating cost on the tip position.

    Attributes:
        tip_matrix: (2, D + 2A) map from the augmented state to the tip (m).
        target: (2,) tip position of the goal (m).
        width: length scale w of the cost (m): 0.5 pendulum, 0.25 cart-pole.
        angle_indices: state coordinates that are angles (augmented with sin, cos).
    """

    tip_matrix: np.ndarray
    target: np.ndarray
    width: float
    angle_indices: tuple[int, ...]

    def tip(self, states: np.ndarray) -> np.ndarray:
        """Tip positions (..., 2) of states (..., D)."""
        return augment(states, self.angle_indices) @ self.tip_matrix.T

    def cost(self, states: np.ndarray) -> np.ndarray:
        """Per-state cost ``1 - exp(-|tip - target|^2 / (2 w^2))``, shape (...)."""
        d2 = np.sum((self.tip(states) - self.target) ** 2, axis=-1)
        return 1.0 - np.exp(-d2 / (2.0 * self.width**2))


@dataclass(frozen=True)
class SuccessSpec:
    """When a real rollout counts as a success (the same test for every learner).

    Attributes:
        radius: over the last ``window`` seconds the tip stays within this
            distance (m) of the target. 0.1 m for both families.
        window: length (s) of the final stretch that is tested. 1 s.
        cart_limit: for the cart-pole, the cart must also stay within
            ``|x_cart| <= cart_limit`` (m) over the window (0.2 m); ``None``
            where there is no cart.
        cart_index: index of the cart position in the state, or ``None``.
    """

    radius: float = 0.1
    window: float = 1.0
    cart_limit: float | None = None
    cart_index: int | None = None

    def holds(self, rollout, cost: CostSpec, dt: float) -> bool:
        """Whether the observed states of ``rollout`` (a ``Rollout``) pass the test,
        the tip given by ``cost`` and ``dt`` the control period."""
        times = rollout.times
        last = rollout.states[times >= times[-1] - self.window - 1e-9 * dt]
        if not np.all(np.isfinite(last)):
            return False
        ok = np.all(np.linalg.norm(cost.tip(last) - cost.target, axis=-1) <= self.radius)
        if self.cart_limit is not None:
            ok = ok and np.all(np.abs(last[:, self.cart_index]) <= self.cart_limit)
        return bool(ok)


@dataclass(frozen=True)
class Physics:
    """Everything family-specific that :class:`~simpilco.systems.System` needs.

    Attributes:
        family: short family name (``"pendulum-spring"``, ``"cartpole-band"``).
        state_names, control_names: labels of the coordinates (with units).
        angle_indices: state coordinates that are angles.
        state_limits: generous bound on ``|x_i|`` per coordinate beyond which a
            trajectory has left its physical bounds (``inf``: unbounded).
        params: ``config -> params``, the physical parameters that
            ``derivative`` and ``energy`` read (stiffness ``k`` included), a
            frozen dataclass registered as a JAX pytree whose leaves are the numbers.
        derivative: ``f(x, u, params) -> dx/dt`` in JAX.
        energy: ``(states, params) -> E``, total mechanical energy (J) in JAX,
            spring or band potential included.
        cost: ``config -> CostSpec``.
        success: the success test.
        draw: ``(axes, x, config) -> None``, draws a state with matplotlib.
        swing: ``(x, config) -> u``, an energy-pumping swing-up feedback (NumPy)
            that ``simpilco simulate --policy swing`` uses to reach the top.
        scale_parameters: fields of ``params`` that are positive physical
            scales (masses, lengths), which a calibration of the simplified
            model may rescale (``residual``'s ``correction = "parameters"``).
    """

    family: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    angle_indices: tuple[int, ...]
    state_limits: tuple[float, ...]
    params: Callable[[Any], Any]
    derivative: Derivative
    energy: Callable[[Any, Any], Any]
    cost: Callable[[Any], CostSpec]
    success: SuccessSpec
    draw: Callable[[Any, np.ndarray, Any], None]
    swing: Callable[[np.ndarray, Any], float]
    scale_parameters: tuple[str, ...] = ()
