"""Long-term prediction of a Gaussian state and the expected return ``J(theta)``.

The state distribution is propagated over the horizon by moment matching
(Deisenroth, Fox & Rasmussen 2015, sec. 4; thesis sec. 3.2). To cover both
standard PILCO and the thesis' difference method, the GP models a state
``s`` that is offset from the real state by a deterministic reference
trajectory ``(x^A_t, u^A_t)``:

.. math::  x^R_t = x^A_t + s_t, \\qquad u^D_t = u^R_t - u^A_t
           \\qquad \\text{(thesis eq. 3.4)}.

One step from ``s_t ~ N(m, S)``:

1. the policy sees the real state ``x^R_t ~ N(m + x^A_t, S)`` and yields
   ``u^R_t`` with moments and ``Cov[s, u] = S V_u``;
2. the joint ``q = [s_t, u^D_t]`` is Gaussian with cross-covariance
   ``S V_u``;
3. the GP input is the feature vector of ``q`` (angles of ``s`` as sin
   and cos); the GP returns the moments of ``Delta = s_{t+1} - s_t`` and
   ``Cov[q, Delta]`` (eq. 3.9-3.12 at a Gaussian input);
4. ``m' = m + mu_Delta``,
   ``S' = S + Sigma_Delta + Cov[s, Delta] + Cov[s, Delta]^T``;
5. the cost is taken of the real state ``x^R_{t+1} ~ N(m' + x^A_{t+1}, S')``
   (eq. 3.5-3.7, 3.13).

With a zero reference this is PILCO's ``propagate.m``.

Optionally (``reference_inputs``, beyond the thesis) the GP also sees the
reference state: its input is ``[features(q), features(x^A_t)]``, the
second block deterministic (zero variance, no cross-covariance), so the
learned difference dynamics may depend on where along the reference the
system is. The moment-matching formulas hold unchanged for an input
covariance that is zero in some coordinates (``B`` and ``R`` stay
positive definite), and ``Cov[q, Delta]`` only involves the first block. Steps 1-2
(:func:`state_control_moments`), step 3 (:func:`gp_at_features`) and the
scan over the horizon (:func:`scan_prediction`) are shared with the
residual model of :mod:`simpilco.engine.residual`. :class:`GPDynamics`
holds the GP, the reference and the static choices;
:func:`~simpilco.engine.evaluation.evaluate_policy` gives the expected
return ``J = sum_{t=1}^{H} E[c(x^R_t)]`` (eq. 3.1/3.7, the constant
``t = 0`` term dropped) and ``dJ/dtheta`` by reverse-mode autodiff through
the whole ``lax.scan`` (eq. 3.15-3.20). The backward pass stores no ``n x n``
array per step: each output pair's kernel products are recomputed from the
pair's ``O(nD)`` inputs (:mod:`simpilco.engine.moment_matching`), and the
pair weights, the same at every step, are stored once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from simpilco.engine.cost import SaturatingCost, expected_cost
from simpilco.engine.gaussian import Gaussian, MomentMatch, symmetrise
from simpilco.engine.kernel import GPPosterior
from simpilco.engine.moment_matching import gp_moments
from simpilco.engine.policies import Policy
from simpilco.engine.trig import feature_moments, features

__all__ = [
    "GPDynamics",
    "Reference",
    "Prediction",
    "zero_reference",
    "dynamics_features",
]


class Reference(NamedTuple):
    """Deterministic reference trajectory (zeros for plain PILCO).

    Attributes:
        states: ``(H + 1, D)`` reference states ``x^A_t``.
        controls: ``(H, F)`` reference controls ``u^A_t``.
    """

    states: jnp.ndarray
    controls: jnp.ndarray


class Prediction(NamedTuple):
    """Predicted real-state distribution over the horizon.

    Attributes:
        means: ``(H + 1, D)`` means of ``x^R_t``.
        covs: ``(H + 1, D, D)`` covariances.
        costs: ``(H + 1,)`` expected costs ``E[c(x^R_t)]``.
        control_means: ``(H, F)`` means of ``u^R_t``.
        control_vars: ``(H, F)`` variances of ``u^R_t``.
    """

    means: jnp.ndarray
    covs: jnp.ndarray
    costs: jnp.ndarray
    control_means: jnp.ndarray
    control_vars: jnp.ndarray


def zero_reference(horizon: int, state_dim: int, control_dim: int) -> Reference:
    """The all-zero reference: propagation is then plain PILCO."""
    return Reference(jnp.zeros((horizon + 1, state_dim)), jnp.zeros((horizon, control_dim)))


def dynamics_features(
    states, controls, angles: Sequence[int], reference_states=None
) -> jnp.ndarray:
    """GP inputs for deterministic ``(states (N, D), controls (N, F))``.

    The order ``[s without angles, u, sin(angles), cos(angles)]`` is the
    one :class:`GPDynamics` feeds the GP; with ``reference_states``
    ``(N, D)`` their features follow (the ``reference_inputs`` model).
    """
    q = jnp.concatenate([jnp.asarray(states), jnp.asarray(controls)], axis=-1)
    out = features(q, angles)
    if reference_states is None:
        return out
    return jnp.concatenate([out, features(jnp.asarray(reference_states), angles)], axis=-1)


def state_control_moments(policy, prepared, mean, cov, ref_x, ref_u, observation_noise=None):
    """Steps 1-2: the joint ``q = [s_t, u^D_t]`` of ``s_t ~ N(mean, cov)``.

    With ``observation_noise`` (``(D,)`` variances ``sigma_o^2``) the policy acts on
    an observation ``y_t = s_t + e_t``, ``e_t ~ N(0, diag(sigma_o^2))`` independent of
    ``s_t``: its moments are taken at ``N(mean, cov + diag(sigma_o^2))`` and, since
    ``E[s_t | y_t]`` is linear in ``y_t`` with ``Cov[s_t, y_t] = cov``,

    .. math::  \\mathrm{Cov}[s_t, u_t] = \\mathrm{Cov}[s_t, y_t]\\, \\mathrm{Cov}[y_t]^{-1}
               \\mathrm{Cov}[y_t, u_t] = \\Sigma\\, V_u,

    ``V_u`` the policy's input-output matrix at the noisy input (exact, as the
    noise-free case is).

    Args:
        policy: static policy description; ``prepared`` its
            :meth:`prepare`-d parameters.
        mean, cov: moments of ``s_t``.
        ref_x, ref_u: the reference ``x^A_t``, ``u^A_t`` (zeros: ``q = [x_t, u_t]``).
        observation_noise: ``(D,)`` noise variance of the state the policy sees, or
            ``None`` (the policy sees ``s_t`` itself, as in PILCO).

    Returns:
        ``(q_mean, q_cov, u)``: the joint's moments and the policy's
        :class:`MomentMatch` of ``u^R_t``.
    """
    seen = cov if observation_noise is None else cov + jnp.diag(observation_noise)
    u: MomentMatch = policy.moments_prepared(prepared, mean + ref_x, seen)
    cross_su = cov @ u.input_output
    q_mean = jnp.concatenate([mean, u.mean - ref_u])
    q_cov = jnp.block([[cov, cross_su], [cross_su.T, u.cov]])
    return q_mean, q_cov, u


def gp_at_features(
    gp: GPPosterior, angles, q_mean, q_cov, known=None
) -> tuple[MomentMatch, jnp.ndarray]:
    """Step 3: the GP's moments at the features of ``q ~ N(q_mean, q_cov)``.

    ``known``: further GP inputs with no uncertainty (the reference state's
    features of the ``reference_inputs`` model), appended after the features.

    Returns:
        ``(h, V_q)``: the GP output's :class:`MomentMatch` (coefficient with
        respect to the features of ``q``) and the features' coefficient
        ``V_q`` with respect to ``q``, so that
        ``Cov[q, h] ~= q_cov V_q h.input_output``
        (:func:`~simpilco.engine.gaussian.chain`).
    """
    gp_in = feature_moments(q_mean, symmetrise(q_cov), angles)
    if known is None:
        return gp_moments(gp, gp_in.mean, gp_in.cov), gp_in.input_output
    n_q, n = gp_in.mean.shape[0], gp_in.mean.shape[0] + known.shape[0]
    cov = jnp.zeros((n, n), dtype=gp_in.cov.dtype).at[:n_q, :n_q].set(gp_in.cov)
    h = gp_moments(gp, jnp.concatenate([gp_in.mean, known]), cov)
    return h._replace(input_output=h.input_output[:n_q]), gp_in.input_output


def _step(policy, angles, prepared, gp: GPPosterior, mean, cov, ref_x, ref_u, see_reference=False):
    D = mean.shape[0]
    q_mean, q_cov, u = state_control_moments(policy, prepared, mean, cov, ref_x, ref_u)
    known = features(ref_x, angles) if see_reference else None
    delta, features_io = gp_at_features(gp, angles, q_mean, q_cov, known)
    cross_sd = (q_cov @ features_io @ delta.input_output)[:D]
    new_mean = mean + delta.mean
    new_cov = symmetrise(cov + delta.cov + cross_sd + cross_sd.T)
    return new_mean, new_cov, u


_step_seeing_reference = partial(_step, see_reference=True)
"""The ``reference_inputs`` step: the reference state's features appended to the GP input."""


def scan_prediction(
    policy, angles, params, gp, cost, init: Gaussian, reference: Reference, step=_step
) -> Prediction:
    """Steps 1-5 over the reference's horizon, for the one-step map ``step``.

    ``step(policy, angles, prepared, gp, mean, cov, ref_x, ref_u)`` returns
    the moments of ``s_{t+1}`` and the policy's :class:`MomentMatch` at
    ``t``. The default is the GP step above; the residual model
    (:mod:`simpilco.engine.residual`) passes its own and shares the scan
    and the costs of ``x^R_t = s_t + x^A_t``.
    """
    prepared = policy.prepare(params)

    def body(carry, ref):
        mean, cov = carry
        ref_x, ref_u, ref_next = ref
        new_mean, new_cov, u = step(policy, angles, prepared, gp, mean, cov, ref_x, ref_u)
        c = expected_cost(cost, new_mean + ref_next, new_cov, angles)
        out = (new_mean + ref_next, new_cov, c, u.mean, jnp.diag(u.cov))
        return (new_mean, new_cov), out

    refs = (reference.states[:-1], reference.controls, reference.states[1:])
    _, (means, covs, costs, u_means, u_vars) = jax.lax.scan(body, (init.mean, init.cov), refs)
    x0 = init.mean + reference.states[0]
    c0 = expected_cost(cost, x0, init.cov, angles)
    return Prediction(
        jnp.concatenate([x0[None], means]),
        jnp.concatenate([init.cov[None], covs]),
        jnp.concatenate([c0[None], costs]),
        u_means,
        u_vars,
    )


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class GPDynamics:
    """The GP dynamics of PILCO and of the thesis' difference model, as a pytree.

    The GP models ``s_t = x^R_t - x^A_t``, the real state's offset from the
    deterministic ``reference`` (module docstring); a zero reference
    (:func:`zero_reference`) is PILCO, where ``s_t`` is the real state.
    ``gp`` and ``reference`` are traced, ``angles`` and
    ``reference_inputs`` static (a new value compiles a new program).

    Attributes:
        gp: dynamics GP on :func:`dynamics_features` inputs, ``D`` outputs
            (``Delta s = s_{t+1} - s_t``).
        reference: ``(x^A, u^A)``; its length sets the horizon ``H``.
        angles: indices of the state's angle coordinates.
        reference_inputs: the GP's inputs end with the reference state's
            features (module docstring).
    """

    gp: GPPosterior
    reference: Reference
    angles: tuple[int, ...]
    reference_inputs: bool = False

    def __post_init__(self):
        object.__setattr__(self, "angles", tuple(self.angles))

    def propagate(
        self, policy: Policy, params: Any, cost: SaturatingCost, init: Gaussian
    ) -> Prediction:
        """Steps 1-5 from ``init``, the distribution of ``s_0`` (PILCO: of ``x_0``;
        the difference model: of ``x^R_0 - x^A_0``); the :class:`Prediction` is of
        the real state ``x^R_t = x^A_t + s_t``."""
        step = _step_seeing_reference if self.reference_inputs else _step
        return scan_prediction(
            policy, self.angles, params, self.gp, cost, init, self.reference, step
        )

    def tree_flatten(self):
        return (self.gp, self.reference), (self.angles, self.reference_inputs)

    @classmethod
    def tree_unflatten(cls, static, traced) -> GPDynamics:
        return cls(*traced, *static)
