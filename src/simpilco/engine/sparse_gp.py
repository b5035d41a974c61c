"""Sparse GPs by the FITC approximation, as PILCO uses them for large data sets.

With ``M`` inducing inputs ``Z`` shared by all outputs (Snelson &
Ghahramani 2006; Quinonero-Candela & Rasmussen 2005, sec. 5), output ``a``
replaces its prior covariance on the training inputs by
``Q_nn + diag(K_nn - Q_nn)`` with ``Q_nn = K_nm K_mm^{-1} K_mn``. With

.. math::  \\Lambda = \\mathrm{diag}(K_{nn} - Q_{nn}) + \\sigma^2 I, \\qquad
           Q = K_{mm} + K_{mn} \\Lambda^{-1} K_{nm},

the posterior at a test point is

.. math::  m(x) = k_{xm} \\beta, \\quad \\beta = Q^{-1} K_{mn} \\Lambda^{-1} y, \\qquad
           \\mathrm{var}(x) = \\alpha^2 - k_{xm} (K_{mm}^{-1} - Q^{-1}) k_{mx}.

This has the form of the exact posterior (:mod:`simpilco.engine.gp`) with
the inducing inputs as training inputs, ``beta`` as above and
``K_mm^{-1} - Q^{-1}`` in place of ``(K + sigma^2 I)^{-1}``. A
:class:`~simpilco.engine.kernel.GPPosterior` built from them is used by the
moment matching unchanged (PILCO's ``gp1.m`` does the same), at a cost
of ``M^2`` instead of ``n^2`` per output pair and step.

The negative log marginal likelihood of FITC (what the inducing inputs
are fitted to) is, by the matrix inversion and determinant lemmas,

.. math::  \\tfrac12 \\big(y^T \\Lambda^{-1} y - c^T c\\big)
           + \\tfrac12 \\big(\\log|B| + \\textstyle\\sum_i \\log\\Lambda_{ii}\\big)
           + \\tfrac n2 \\log 2\\pi,

with ``K_mm = L L^T``, ``V = L^{-1} K_mn``, ``B = I + V Lambda^{-1} V^T =
L_B L_B^T`` and ``c = L_B^{-1} V Lambda^{-1} y``. As in PILCO's
``train.m``, the hyperparameters are those of the full GP.
:func:`fit_inducing_inputs` then optimises the inducing inputs on this
likelihood from a random subset of the training inputs, as ``train.m``
does; the learners instead take :func:`select_inducing_inputs`, a
farthest-point spread over the data, because the fitted ones made a
cart-pole's predicted cost worse (``docs/notes/sparse-gp.md``). When ``Z``
is the whole training set, FITC is the exact GP.

Padded points (mask 0) get zero weight in ``Lambda^{-1}``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from simpilco.engine.gp import posterior_from_weights
from simpilco.engine.kernel import (
    GPData,
    GPHyperparameters,
    GPPosterior,
    kernel_matrix,
    noise_variance,
)

__all__ = [
    "INDUCING_JITTER",
    "SparseGPFit",
    "fitc_negative_log_likelihood",
    "fitc_posterior",
    "initial_inducing_inputs",
    "select_inducing_inputs",
    "fit_inducing_inputs",
]

INDUCING_JITTER = 1e-6
"""Added to the diagonal of ``K_mm``, relative to the signal variance (PILCO's ridge)."""


class SparseGPFit(NamedTuple):
    """Result of :func:`fit_inducing_inputs`.

    Attributes:
        inducing: ``(M, D)`` fitted inducing inputs.
        posterior: the FITC posterior for them.
        negative_log_likelihood: ``(E,)`` FITC negative log marginal likelihood.
        iterations: L-BFGS iterations taken.
    """

    inducing: jnp.ndarray
    posterior: GPPosterior
    negative_log_likelihood: np.ndarray
    iterations: int


def _factors(inducing, data: GPData, log_l, log_sf, noise_var):
    """Cholesky factors and weights of one output (see the module docstring)."""
    sf2 = jnp.exp(2.0 * log_sf)
    M = inducing.shape[0]
    K_mm = kernel_matrix(inducing, inducing, log_l, log_sf) + INDUCING_JITTER * sf2 * jnp.eye(M)
    K_mn = kernel_matrix(inducing, data.inputs, log_l, log_sf)
    L = jnp.linalg.cholesky(K_mm)
    V = jax.scipy.linalg.solve_triangular(L, K_mn, lower=True)
    lam = jnp.maximum(sf2 - (V * V).sum(0), 0.0) + noise_var
    w = data.mask / lam
    B = jnp.eye(M) + (V * w[None, :]) @ V.T
    L_B = jnp.linalg.cholesky(B)
    return L, V, lam, w, L_B


def _nll_one(inducing, data: GPData, y, log_l, log_sf, noise_var):
    _, V, lam, w, L_B = _factors(inducing, data, log_l, log_sf, noise_var)
    r = y * data.mask
    c = jax.scipy.linalg.solve_triangular(L_B, V @ (w * r), lower=True)
    quad = (w * r * r).sum() - c @ c
    log_det = 2.0 * jnp.log(jnp.diag(L_B)).sum() + (data.mask * jnp.log(lam)).sum()
    n = data.mask.sum()
    return 0.5 * quad + 0.5 * log_det + 0.5 * n * jnp.log(2.0 * jnp.pi)


@jax.jit
def fitc_negative_log_likelihood(
    data: GPData, hyper: GPHyperparameters, inducing: jnp.ndarray
) -> jnp.ndarray:
    """``(E,)`` FITC negative log marginal likelihood of each output."""
    return jax.vmap(_nll_one, in_axes=(None, None, 1, 0, 0, 0))(
        inducing,
        data,
        data.targets,
        hyper.log_lengthscales,
        hyper.log_signal_std,
        noise_variance(hyper),
    )


@jax.jit
def fitc_posterior(data: GPData, hyper: GPHyperparameters, inducing: jnp.ndarray) -> GPPosterior:
    """The FITC posterior as a :class:`~simpilco.engine.kernel.GPPosterior` on ``inducing``."""
    M = inducing.shape[0]
    eye = jnp.eye(M)

    def one(y, log_l, log_sf, noise_var):
        L, V, _, w, L_B = _factors(inducing, data, log_l, log_sf, noise_var)
        c = jax.scipy.linalg.solve_triangular(L_B, V @ (w * y * data.mask), lower=True)
        # beta = L^{-T} L_B^{-T} c;  K_mm^{-1} - Q^{-1} = L^{-T} (I - B^{-1}) L^{-1}.
        beta = jax.scipy.linalg.solve_triangular(
            L.T, jax.scipy.linalg.solve_triangular(L_B.T, c, lower=False), lower=False
        )
        L_inv = jax.scipy.linalg.solve_triangular(L, eye, lower=True)
        B_inv = jax.scipy.linalg.cho_solve((L_B, True), eye)
        inv_k = L_inv.T @ (eye - B_inv) @ L_inv
        return beta, 0.5 * (inv_k + inv_k.T)

    beta, inv_k = jax.vmap(one, in_axes=(1, 0, 0, 0))(
        data.targets, hyper.log_lengthscales, hyper.log_signal_std, noise_variance(hyper)
    )
    return posterior_from_weights(inducing, beta, inv_k, hyper)


def _check_size(inputs, n_inducing: int) -> np.ndarray:
    inputs = np.asarray(inputs, dtype=np.float64)
    if not 0 < n_inducing <= len(inputs):
        raise ValueError(
            f"n_inducing must be between 1 and the number of inputs ({len(inputs)}), "
            f"got {n_inducing}"
        )
    return inputs


def initial_inducing_inputs(inputs, n_inducing: int, seed: int) -> jnp.ndarray:
    """A random subset of ``n_inducing`` distinct training inputs (PILCO's start)."""
    inputs = _check_size(inputs, n_inducing)
    rows = np.random.default_rng(seed).choice(len(inputs), size=n_inducing, replace=False)
    return jnp.asarray(inputs[np.sort(rows)])


def select_inducing_inputs(inputs, n_inducing: int, hyper: GPHyperparameters) -> jnp.ndarray:
    """``n_inducing`` training inputs spread over the data (greedy farthest points).

    Distances are measured in units of the lengthscales (their geometric
    mean over the outputs). The first point is the most recent input; each
    next one is the input farthest from all chosen so far, so every region
    the data visit, however sparsely (the few points of a first swing-up),
    gets an inducing input. Deterministic; ``O(n M)``.
    """
    inputs = _check_size(inputs, n_inducing)
    n = len(inputs)
    scaled = inputs / np.exp(np.asarray(hyper.log_lengthscales).mean(0))
    chosen = [n - 1]
    distance = ((scaled - scaled[-1]) ** 2).sum(1)
    for _ in range(n_inducing - 1):
        nxt = int(np.argmax(distance))
        chosen.append(nxt)
        distance = np.minimum(distance, ((scaled - scaled[nxt]) ** 2).sum(1))
    return jnp.asarray(inputs[np.sort(chosen)])


@jax.jit
def _summed_nll_and_grad(flat, data, hyper):
    def total(f):
        return fitc_negative_log_likelihood(data, hyper, f.reshape(-1, data.inputs.shape[1])).sum()

    return jax.value_and_grad(total)(flat)


def fit_inducing_inputs(
    data: GPData, hyper: GPHyperparameters, start: jnp.ndarray, max_iter: int = 200
) -> SparseGPFit:
    """Optimise the shared inducing inputs on the summed FITC likelihood.

    The hyperparameters stay fixed (those of the full GP, as in PILCO's
    ``train.m``); L-BFGS runs from ``start`` for at most ``max_iter``
    iterations. If the optimum is worse than the start (or not finite),
    the start is kept.
    """
    shape = start.shape
    x0 = np.asarray(start, dtype=np.float64).ravel()

    def fun(f):
        value, grad = _summed_nll_and_grad(jnp.asarray(f), data, hyper)
        value = float(value)
        if not np.isfinite(value):
            return 1e300, np.zeros_like(f)
        return value, np.asarray(grad, dtype=np.float64)

    start_value = fun(x0)[0]
    res = scipy.optimize.minimize(
        fun, x0, jac=True, method="L-BFGS-B", options={"maxiter": max_iter}
    )
    best = res.x if np.isfinite(res.fun) and res.fun <= start_value else x0
    inducing = jnp.asarray(best.reshape(shape))
    nll = np.asarray(fitc_negative_log_likelihood(data, hyper, inducing))
    return SparseGPFit(inducing, fitc_posterior(data, hyper, inducing), nll, int(res.nit))
