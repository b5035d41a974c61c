"""Exact moment matching of squared-exponential GPs at a Gaussian input.

For a test input ``x ~ N(m, S)`` and training inputs ``x_i`` let
``nu_i = x_i - m``. Output ``a`` has lengthscales ``Lambda_a`` and signal
variance ``alpha_a^2``. Following Deisenroth (2010, thesis sec. 2.3.2;
Deisenroth, Fox & Rasmussen 2015, eq. 14-25) and PILCO's ``gp0.m``:

Mean (eq. 14-16), with ``B_a = Lambda_a^{-1/2} S Lambda_a^{-1/2} + I``:

.. math::  q_{ai} = \\frac{\\alpha_a^2}{\\sqrt{|B_a|}}
           \\exp\\big(-\\tfrac12 \\nu_i^T (S + \\Lambda_a)^{-1} \\nu_i\\big), \\quad
           \\mu_a = \\beta_a^T q_a.

Input-output coefficient (eq. 25; ``Cov[x, h_a] = S V_a``):

.. math::  V_a = \\sum_i \\beta_{ai} q_{ai} (S + \\Lambda_a)^{-1} \\nu_i.

Second moments (eq. 17-23), with ``R = S(\\Lambda_a^{-1} + \\Lambda_b^{-1}) + I``
and ``z_{ij} = \\Lambda_a^{-1}\\nu_i + \\Lambda_b^{-1}\\nu_j``:

.. math::  Q_{ij} = \\frac{k_a(x_i, m) k_b(x_j, m)}{\\sqrt{|R|}}
           \\exp\\big(\\tfrac12 z_{ij}^T R^{-1} S z_{ij}\\big),

``E[h_a h_b] = beta_a^T Q beta_b`` plus, for ``a = b``, the expected model
variance ``alpha_a^2 - tr((K_a + sigma_a^2 I)^{-1} Q)``. Both are
``sum_ij W_ij Q_ij`` with the pair weights
``W = beta_a beta_b^T - [a = b] (K_a + sigma_a^2 I)^{-1}`` precomputed in
:class:`~simpilco.engine.kernel.GPPosterior`, so each pair costs one fused pass
of ``n^2`` exponentials. The exponent is expanded as
``log k_a(i) + log k_b(j) + a_i^T M a_i + b_j^T M b_j + 2 a_i^T M b_j``
with ``M = R^{-1} S / 2``, ``a_i = Lambda_a^{-1} nu_i``, ``b_j =
Lambda_b^{-1} nu_j``: no ``n x n x D`` intermediate is formed.

Predictions are of the latent function (no observation noise added).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from simpilco.engine.gaussian import MomentMatch, symmetrise
from simpilco.engine.kernel import GPPosterior, output_pairs

__all__ = ["gp_moments", "gp_mean_moments"]


def _mean_and_io(inputs, beta, log_l, log_sf, mean, cov):
    """Mean and input-output coefficient of one output (eq. 14-16, 25)."""
    inv_l = jnp.exp(-log_l)
    nu = inputs - mean
    scaled = nu * inv_l
    D = mean.shape[0]
    B = inv_l[:, None] * cov * inv_l[None, :] + jnp.eye(D)
    # B is SPD and small (D x D): invert it once; a solve with n right-hand
    # sides is far slower on XLA's CPU backend.
    chol = jnp.linalg.cholesky(B)
    B_inv = jax.scipy.linalg.cho_solve((chol, True), jnp.eye(D))
    t = scaled @ B_inv  # rows: B^{-1} Lambda^{-1/2} nu_i
    q = jnp.exp(-0.5 * (scaled * t).sum(1))
    c = jnp.exp(2.0 * log_sf) / jnp.prod(jnp.diag(chol))
    lb = q * beta * c
    return lb.sum(), (t * inv_l).T @ lb


def _pair_second_moment(nu, log_l_a, log_sf_a, log_l_b, log_sf_b, cov, weights):
    """``sum_ij W_ij Q_ij`` for one output pair (eq. 17-23).

    With ``P = Lambda_a^{-1} + Lambda_b^{-1}`` (diagonal) the matrix
    ``R = S P + I`` is similar to the SPD ``R~ = P^{1/2} S P^{1/2} + I``, so
    ``|R| = |R~|`` and ``M = R^{-1} S / 2 = P^{-1/2} (I - R~^{-1}) P^{-1/2} / 2``:
    one small Cholesky factorisation, and ``M`` exactly symmetric.
    """
    D = cov.shape[0]
    inv_a = jnp.exp(-2.0 * log_l_a)
    inv_b = jnp.exp(-2.0 * log_l_b)
    p_sqrt = jnp.sqrt(inv_a + inv_b)
    R_sym = p_sqrt[:, None] * cov * p_sqrt[None, :] + jnp.eye(D)
    chol = jnp.linalg.cholesky(R_sym)
    R_inv = jax.scipy.linalg.cho_solve((chol, True), jnp.eye(D))
    M = 0.5 * (jnp.eye(D) - R_inv) / (p_sqrt[:, None] * p_sqrt[None, :])
    a = nu * inv_a
    b = nu * inv_b
    aM = a @ M
    row = 2.0 * log_sf_a - 0.5 * (nu * a).sum(1) + (aM * a).sum(1)
    col = 2.0 * log_sf_b - 0.5 * (nu * b).sum(1) + ((b @ M) * b).sum(1)
    exponent = row[:, None] + col[None, :] + 2.0 * aM @ b.T
    return (weights * jnp.exp(exponent)).sum() / jnp.prod(jnp.diag(chol))


def _moments(inputs, beta, log_l, log_sf, mean, cov, pair_weights, model_variance):
    E = beta.shape[0]
    mu, io = jax.vmap(_mean_and_io, in_axes=(None, 0, 0, 0, None, None))(
        inputs, beta, log_l, log_sf, mean, cov
    )
    pa, pb = output_pairs(E)
    nu = inputs - mean
    # Checkpointed: the backward pass recomputes each pair's n x n exponentials
    # from the pair's O(nD) inputs rather than storing them for every pair and
    # step of the horizon (which would take pairs n^2 H 8 bytes), and that is
    # faster on this CPU too (cart-pole gradient at n = 280: 270 ms with, 408 ms
    # without).
    pair = jax.checkpoint(_pair_second_moment)
    # One pair after the other (unrolled, at most E(E+1)/2 = 10 for the
    # cart-pole): a vmapped pass forms all pairs' n x n exponents at once and
    # falls out of cache as n grows (cart-pole, per call: n = 400 4.5 ms
    # vmapped, 3.8 ms unrolled; n = 800 41 ms vmapped, 8.4 ms unrolled).
    second = jnp.stack(
        [
            pair(nu, log_l[a], log_sf[a], log_l[b], log_sf[b], cov, pair_weights[k])
            for k, (a, b) in enumerate(zip(pa.tolist(), pb.tolist(), strict=True))
        ]
    )
    S = jnp.zeros((E, E), dtype=mean.dtype).at[pa, pb].set(second)
    S = S + jnp.triu(S, 1).T
    if model_variance:
        S = S + jnp.diag(jnp.exp(2.0 * log_sf))
    S = S - jnp.outer(mu, mu)
    return MomentMatch(mu, symmetrise(S), io.T)


def gp_moments(post: GPPosterior, mean: jnp.ndarray, cov: jnp.ndarray) -> MomentMatch:
    """Moments of the GP prediction ``h(x)`` for ``x ~ N(mean, cov)``.

    The covariance includes each output's expected model variance
    ``E_x[var_f[h_a(x)]]`` (uncertainty about the function), not the
    observation noise.

    Args:
        post: fitted :class:`~simpilco.engine.kernel.GPPosterior`, ``E`` outputs on ``D`` inputs.
        mean: ``(D,)`` input mean.
        cov: ``(D, D)`` input covariance.

    Returns:
        ``MomentMatch``: ``(E,)`` mean, ``(E, E)`` covariance, ``(D, E)`` ``V``.
    """
    return _moments(
        post.inputs,
        post.beta,
        post.log_lengthscales,
        post.log_signal_std,
        mean,
        cov,
        post.pair_weights,
        model_variance=True,
    )


def gp_mean_moments(
    inputs: jnp.ndarray,
    beta: jnp.ndarray,
    log_lengthscales: jnp.ndarray,
    log_signal_std: jnp.ndarray,
    mean: jnp.ndarray,
    cov: jnp.ndarray,
) -> MomentMatch:
    """Moments of a GP posterior *mean* function ``sum_i beta_i k(x_i, x)``.

    This is a deterministic function of ``x`` (PILCO's ``gp2.m``), used for
    the RBF policy: there is no model-variance term.

    Args:
        inputs: ``(n, D)`` centres.
        beta: ``(E, n)`` weights.
        log_lengthscales: ``(E, D)``.
        log_signal_std: ``(E,)``.
        mean: ``(D,)``, cov: ``(D, D)``: the Gaussian input.
    """
    pa, pb = output_pairs(beta.shape[0])
    weights = beta[pa][:, :, None] * beta[pb][:, None, :]
    return _moments(
        inputs, beta, log_lengthscales, log_signal_std, mean, cov, weights, model_variance=False
    )
