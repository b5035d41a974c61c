"""A fitted force that corrects the simplified model where the control acts (``residual``).

Much of what a simplified model of a robot gets wrong is a force on the
coordinates the motors drive: a band or a spring pulling the cart,
friction left out, a wrong actuator gain. In control terms, a *matched*
disturbance. The ``residual`` learner fits such a force to the real
transitions before it trains its GP, so the GP is left with what the force
cannot explain (on ``cartpole-band/k25``, after one rollout, the residual
spread falls 4-18 fold, below).

The force is linear in the GP's input features plus a constant,

.. math::  d_W(x, u) = W^T b(x, u), \\qquad
           b(x, u) = [\\phi(x, u), 1], \\qquad W \\in \\mathbb R^{p \\times F},

``phi`` the :func:`~simpilco.engine.propagation.dynamics_features`
(angles as sine and cosine, so ``b`` is bounded in them). It is added to
the clipped control of the simplified model's dynamics ``dx/dt = g(x, u)``
and acts all through the control period
(:meth:`~simpilco.systems.System.simplified_step_forced`; the force
itself is not clipped, a band can pull harder than the motor):

.. math::  f_W(x_t, u) = x(t + \\Delta t), \\qquad
           \\dot x(s) = g\\big(x(s), \\bar u + d_W(x(s), \\bar u)\\big), \\qquad
           \\bar u = \\mathrm{clip}(u, \\pm u_{max}),

integrated as the simplified model is (RK4 sub-steps, ``d_W`` at every
stage). For the band cart-pole ``d_W = -k x_c`` is then the real system.
The first ``residual`` runs of version 0.1.0 held the force at
``d_W(x_t, \\bar u)`` over the period (``held=True``, kept for those runs):
a restoring force held over a step adds energy, and with the exact band the model's cart oscillation
grew from 0.2 m to 4.1 m in 40 steps on ``cartpole-band/k50`` (the real
one stays within 0.2 m), which the fit could only partly offset with
other coefficients.

``W`` minimises the scaled one-step error over every real transition plus
a prior on the size of each term of the force,

.. math::  L(W) = \\sum_t \\sum_i \\Big(\\frac{x_{t+1,i} - f_W(x_t, u_t)_i}{s_i}\\Big)^2
                 + \\sum_{j, f} \\max\\Big(\\mu \\frac{r_j^2}{u_{max}^2}, \\lambda\\Big) W_{jf}^2,

``s_i`` the spread of the uncorrected errors ``x_{t+1,i} - f_0(x_t, u_t)_i``,
``r_j`` how far feature ``j`` can reach (:func:`feature_half_ranges`: a
control ``u_max``, a sine, cosine or the constant 1, a state coordinate the
largest ``|x_j|`` in the data), ``mu = 0.1`` and ``lambda = 1e-4``: a term
that reaches ``u_max / sqrt(mu)``, about 3 ``u_max``, at the edge of its
feature's range costs as much as one transition the model misses by the
uncorrected spread. Nonlinear least squares from ``W = 0``
(``scipy.optimize.least_squares``, Jacobian by JAX). With ``W = 0``,
``f_W`` is the simplified model.

The prior is what keeps the force from extrapolating what the data do not
determine. On ``MountainCarContinuous-v0`` the first policy pushes at
``u`` in ``[0.986, 1]`` all through its rollout, so the data cannot tell the
coefficient of ``u`` from the constant; with ``lambda`` alone (version
0.4.0) the fit took ``-5.9 u + 5.4``, a force of 11 where the next policy
pushed at ``-1``, and its one-step errors on that next rollout were 6.7 and
13.6 times the uncorrected model's (position, velocity). With the prior:
``-1.14 u + 0.73`` (2 at ``u = -1``), and 0.12 and 0.15 times. On ``cartpole-band/k25``
(three first rollouts) the band's coefficient moves from -24.77, -25.05,
-24.89 to -24.60, -24.92, -24.82 and the errors on the next rollout stay
within 0.003 of the same ratios.

This is a parametric prior in the sense of Chatzilygeroudis & Mouret
(2018, Black-DROPS with priors), with the parameters a force rather than
the model's masses and lengths, so it needs nothing of the system but its
simplified step. Measured on ``cartpole-band/k25`` from the first real
rollout (40 transitions, seeds 0 and 1): the coefficient of the cart
position is -24.7 and -25.3 N/m (the band: -25), and on seed 0 the spread
of the errors falls from (0.042, 0.81, 2.1, 0.11) to (0.012, 0.030, 0.094,
0.014) (x, dx, dtheta, theta). On ``cartpole-band/k50``: -49.8 and -50.2.
The held force of before read -23.8 and -24.3 (k50: -45.3, -46.3), with a
spurious damping of the cart's velocity (-1.0 N s/m; k50: -2.1) to offset
the energy it added.

A force where the control acts cannot express a wrong mass or length: those
change every coordinate's acceleration, the pole's as well as the cart's.
With ``calibrate`` (``correction = "parameters"``) the fit also rescales the
simplified model's physical scales (:attr:`~simpilco.systems.System.scale_parameters`:
masses and lengths), each ``p_k = p_k^0 e^{s_k}``, with a log-normal prior,

.. math::  L(W, s) = L(W) + \\sum_k (s_k / \\sigma_s)^2, \\qquad \\sigma_s = 0.5,

so a factor of ``e^{0.5} = 1.65`` costs as much as one transition missed by the
uncorrected spread; the force still takes friction and the band. On
``cartpole-mismatch/k25`` (simplified masses 0.65 and 0.375 kg and length
0.625 m, real 0.5 each), from the first rollout of seeds 0-2: masses
0.49-0.51 and 0.44-0.47 kg, length 0.50-0.52 m, and on the next rollout the
spread of the errors in ``dtheta`` is 0.09-0.16 rad/s against 0.67-0.89 with the
force alone (2.4-3.1 uncorrected).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import least_squares

from simpilco.engine.propagation import dynamics_features
from simpilco.engine.trig import feature_indices
from simpilco.errors import ConfigError
from simpilco.systems import LearningSystem
from simpilco.systems.composed import ComposedSystem
from simpilco.systems.protocols import CalibratableSystem

__all__ = [
    "Correction",
    "CorrectedSystem",
    "SPREAD_FLOOR",
    "corrected_step",
    "declared_scales",
    "feature_half_ranges",
    "fit_correction",
    "scale_names",
]

PRIOR_WEIGHT = 0.1
"""``mu`` of the module docstring."""

RIDGE = 1e-4
"""``lambda`` of the module docstring."""

SCALE_PRIOR_STD = 0.5
"""``sigma_s`` of the module docstring."""

SPREAD_FLOOR = 1e-6
"""The smallest spread an error or a feature is scaled by (a coordinate the simplified model
gets exactly is not divided by zero)."""


class Correction(NamedTuple):
    """A fitted force and how well it explains the data.

    Attributes:
        weights: ``(p, F)`` ``W`` of the module docstring.
        error_std_before: ``(D,)`` spread of ``x_{t+1} - f_0(x_t, u_t)``.
        error_std_after: ``(D,)`` spread of ``x_{t+1} - f_W(x_t, u_t)``.
        log_scales: ``(S,)`` ``s`` of the module docstring (empty: not calibrated).
        parameters: ``(name, value)`` of each rescaled parameter of the simplified model.
    """

    weights: np.ndarray
    error_std_before: np.ndarray
    error_std_after: np.ndarray
    log_scales: np.ndarray
    parameters: tuple[tuple[str, float], ...]


def _basis(x, u, angles):
    """``b(x, u) = [phi(x, u), 1]`` for one state ``(D,)`` and control ``(F,)``."""
    phi = dynamics_features(x[None], u[None], angles)[0]
    return jnp.concatenate([phi, jnp.ones(1, dtype=phi.dtype)])


def corrected_step(system, weights, x, u, held: bool = False, extra=None, log_scales=()):
    """``f_W(x, u)`` of the module docstring (pure JAX); ``held``: the force of ``(x, u)``
    held over the period (the model of version 0.1.0's first ``residual`` runs);
    ``extra(x, u)``, if given, a further force added to the fitted one; ``log_scales``
    ``(S,)``, if not empty, the simplified model's scales ``s``."""
    x = jnp.asarray(x, dtype=float)
    u = jnp.clip(jnp.reshape(jnp.asarray(u, dtype=x.dtype), (-1,)), -system.u_max, system.u_max)
    angles = tuple(system.angle_indices)

    def fitted(xi, ui):
        return _basis(xi, ui, angles) @ weights

    force = fitted
    if held:
        start = fitted(x, u)

        def force(_x, _u):
            return start

    step = system.simplified_step_forced
    if np.size(log_scales):  # static: an empty array means the model's own scales
        step = system.rescaled_model(log_scales).step_forced
    if extra is None:
        return step(x, u, force)
    return step(x, u, lambda xi, ui: force(xi, ui) + extra(xi, ui))


@dataclass(frozen=True)
class _ForcedStep:
    """``(W, s, x, u) -> f_W(x, u)`` for one system: static, equal for equal systems."""

    system: Any
    held: bool

    def __call__(self, weights, log_scales, x, u):
        return corrected_step(self.system, weights, x, u, self.held, log_scales=log_scales)


class CorrectedSystem(ComposedSystem):
    """``system`` with its simplified model ``f`` wrapped as ``f_W``.

    The task and the real system are ``system``'s own, so the CMA-ES search and
    the propagation use it as they use the system
    (:mod:`simpilco.learners.initial_policy`, :mod:`simpilco.engine.residual`).
    Its :attr:`simplified_step` carries ``W`` and ``s`` as traced data, so the
    programs compiled for one fit serve the next (every ``residual`` iteration refits).

    Attributes:
        base: the system corrected.
        weights: ``(p, F)`` ``W`` of the module docstring.
        held: the force of ``(x_t, u_t)`` held over the period instead of acting
            along it.
        log_scales: ``(S,)`` ``s`` of the module docstring; empty: the model's own scales.
    """

    def __init__(self, system: LearningSystem, weights, held: bool = False, log_scales=()):
        self.base = system
        self.weights = jnp.asarray(weights, dtype=float)
        self.held = held
        self.log_scales = jnp.asarray(log_scales, dtype=float)
        self.task, self.real = system.task, system.real
        self.model = _CorrectedModel(_ForcedStep(system, held), self.weights, self.log_scales)

    @classmethod
    def from_arrays(cls, system: LearningSystem, arrays, held: bool = False) -> CorrectedSystem:
        """The corrected model a ``residual`` policy file holds (its ``correction_weights``
        and, from version 0.9.8 on, ``correction_log_scales``)."""
        log_scales = arrays.get("correction_log_scales", ())
        return cls(system, arrays["correction_weights"], held, log_scales)

    @property
    def name(self) -> str:
        """The corrected system's name."""
        return self.base.name

    @property
    def config(self):
        """The corrected system's configuration."""
        return self.base.config

    @property
    def model_error(self) -> tuple[tuple[str, float], ...]:
        """The corrected system's known model error."""
        return self.base.model_error

    @property
    def simplified_step(self) -> jax.tree_util.Partial:
        """``f_W(x, u)``: the simplified step with the fitted force (a pytree, ``W`` and
        ``s`` its leaves)."""
        return jax.tree_util.Partial(self.model.forced, self.weights, self.log_scales)


@dataclass(frozen=True)
class _CorrectedModel:
    """``f_W`` as a :class:`~simpilco.systems.SimplifiedModel`."""

    forced: _ForcedStep
    weights: jax.Array
    log_scales: jax.Array

    def step(self, x, u):
        return self.forced(self.weights, self.log_scales, x, u)

    def step_forced(self, x, u, force):
        """``f_W`` with a further ``force`` where the control acts."""
        system, held = self.forced.system, self.forced.held
        return corrected_step(system, self.weights, x, u, held, force, self.log_scales)


def feature_half_ranges(system, states: np.ndarray) -> np.ndarray:
    """``(p,)`` how far each basis feature of ``b(x, u)`` can reach, ``r_j``.

    In the order of :func:`~simpilco.engine.propagation.dynamics_features`
    (the features of ``[x, u]``, :func:`~simpilco.engine.trig.feature_indices`)
    and the constant: a state coordinate (not an angle) reaches the largest
    ``|x_j|`` of the data, a control ``u_max``, a sine or cosine 1, the
    constant 1.
    """
    angles = tuple(system.angle_indices)
    state_reach = np.maximum(np.abs(states).max(0), SPREAD_FLOOR)
    q_reach = np.concatenate([state_reach, np.full(system.control_dim, system.u_max)])
    augmented = np.concatenate([q_reach, np.ones(2 * len(angles))])
    return np.append(augmented[list(feature_indices(len(q_reach), angles))], 1.0)


def _errors(flat, step: _ForcedStep, shape: tuple[int, int, int], x, u, x_next):
    """``x_{t+1} - f_W(x_t, u_t)`` for ``flat = [s, vec(W)]`` of ``shape = (S, p, F)``."""
    scales, p, controls = shape
    weights = jnp.reshape(flat[scales:], (p, controls))
    return x_next - jax.vmap(partial(step, weights, flat[:scales]))(x, u)


def _scaled(flat, step, shape, x, u, x_next, scale, prior):
    """The least-squares residuals: the errors over ``scale``, then the prior's ``prior * flat``."""
    errors = _errors(flat, step, shape, x, u, x_next)
    return jnp.concatenate([(errors / scale).ravel(), prior * flat])


# The step and the shape are static, the data traced: the fit of every iteration of a run
# (and of a later run, through the persistent cache) reuses the programs of its shapes.
_errors_program = jax.jit(_errors, static_argnums=(1, 2))
_scaled_program = jax.jit(_scaled, static_argnums=(1, 2))
_scaled_jacobian = jax.jit(jax.jacfwd(_scaled), static_argnums=(1, 2))


def fit_correction(
    system,
    trajectories: Sequence[tuple[np.ndarray, np.ndarray]],
    held: bool = False,
    prior_weight: float = PRIOR_WEIGHT,
    calibrate: bool = False,
) -> Correction:
    """Fit ``W`` (and with ``calibrate`` the scales ``s``) to real ``(states (H+1, D),
    controls (H, F))`` pairs (module docstring; ``prior_weight`` is ``mu``).

    Raises:
        ConfigError: ``calibrate`` on a system with no physical scales to fit.
    """
    names = scale_names(system) if calibrate else ()
    S = len(names)
    angles = tuple(system.angle_indices)
    x = jnp.asarray(np.concatenate([s[:-1] for s, _ in trajectories]), dtype=float)
    u = jnp.asarray(np.concatenate([c for _, c in trajectories]), dtype=float)
    x_next = jnp.asarray(np.concatenate([s[1:] for s, _ in trajectories]), dtype=float)
    p = int(_basis(x[0], u[0], angles).shape[0])
    F = u.shape[1]
    step, shape = _ForcedStep(system, held), (S, p, F)
    before = np.asarray(_errors_program(jnp.zeros(S + p * F), step, shape, x, u, x_next))
    scale = jnp.asarray(np.maximum(before.std(0), SPREAD_FLOOR))
    reach = prior_weight**0.5 * feature_half_ranges(system, np.asarray(x)) / system.u_max
    force_prior = np.sqrt(np.maximum(np.repeat(reach**2, F), RIDGE))
    prior = jnp.asarray(np.concatenate([np.full(S, 1.0 / SCALE_PRIOR_STD), force_prior]))
    data = (x, u, x_next, scale, prior)
    solution = least_squares(
        lambda w: np.asarray(_scaled_program(jnp.asarray(w), step, shape, *data)),
        np.zeros(S + p * F),
        jac=lambda w: np.asarray(_scaled_jacobian(jnp.asarray(w), step, shape, *data)),
    )
    after = np.asarray(_errors_program(jnp.asarray(solution.x), step, shape, x, u, x_next))
    log_scales = solution.x[:S]
    nominal = system.scale_values if S else ()
    parameters = tuple(
        (name, float(value * np.exp(s)))
        for name, value, s in zip(names, nominal, log_scales, strict=True)
    )
    weights = np.reshape(solution.x[S:], (p, F))
    return Correction(weights, before.std(0), after.std(0), log_scales, parameters)


def declared_scales(system) -> tuple[str, ...]:
    """The physical scales ``system`` names for a calibration (``()``: none)."""
    return tuple(system.scale_parameters) if isinstance(system, CalibratableSystem) else ()


def scale_names(system) -> tuple[str, ...]:
    """The physical scales ``calibrate`` fits, or a :class:`ConfigError` naming the system."""
    names = declared_scales(system)
    if not names:
        raise ConfigError(
            f"correction = 'parameters' fits the simplified model's masses and lengths, and "
            f"{system.name!r} declares none (a built-in system does); use correction = 'auto' "
            "(the default, which then fits the force alone) or 'force'"
        )
    return names
