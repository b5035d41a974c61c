"""Independent squared-exponential GPs, one per output: posterior, prediction and fitting.

With the kernel and the padded data of :mod:`simpilco.engine.kernel`, the
posterior mean and variance of output ``a`` at a point are (thesis
eq. 3.11-3.12)

.. math::  m_a(x) = k_*^T \\beta_a, \\quad \\beta_a = (K_a + \\sigma_a^2 I)^{-1} y_a,
           \\qquad \\mathrm{var}_a(x) = \\alpha_a^2 - k_*^T (K_a + \\sigma_a^2 I)^{-1} k_*.

:func:`fit_gp` chooses the hyperparameters by penalised evidence
maximisation (:mod:`simpilco.engine.gp_training`) and returns this
posterior for them.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from simpilco.engine.gp_training import (
    initial_hyperparameters,
    log_marginal_likelihood,
    optimise_hyperparameters,
)
from simpilco.engine.kernel import (
    GPData,
    GPHyperparameters,
    GPPosterior,
    kernel_matrix,
    make_data,
    noise_variance,
    output_pairs,
    regularised_kernel,
)

__all__ = [
    "GPFit",
    "posterior",
    "posterior_from_weights",
    "fit_gp",
    "predict",
]


class GPFit(NamedTuple):
    """Result of :func:`fit_gp`.

    Attributes:
        hyperparameters: the best hyperparameters found, per output.
        posterior: the posterior for them.
        log_likelihood: ``(E,)`` log marginal likelihood per output (no penalty).
        restart_objectives: ``(R, E)`` penalised negative log likelihood reached
            by each restart for each output.
        chosen_restart: ``(E,)`` index of the restart kept for each output.
    """

    hyperparameters: GPHyperparameters
    posterior: GPPosterior
    log_likelihood: np.ndarray
    restart_objectives: np.ndarray
    chosen_restart: np.ndarray


@jax.jit
def _cholesky_factors(data: GPData, hyper: GPHyperparameters, jitter: jnp.ndarray):
    def one(log_l, log_sf, noise_var):
        K = regularised_kernel(data, log_l, log_sf, noise_var)
        return jnp.linalg.cholesky(K + jitter * jnp.eye(K.shape[0]))

    return jax.vmap(one)(hyper.log_lengthscales, hyper.log_signal_std, noise_variance(hyper))


@jax.jit
def _posterior_from_cholesky(data: GPData, hyper: GPHyperparameters, chol: jnp.ndarray):
    n = data.inputs.shape[0]
    eye = jnp.eye(n)
    m = data.mask

    def one(L, y):
        inv_k = jax.scipy.linalg.cho_solve((L, True), eye) * (m[:, None] * m[None, :])
        beta = jax.scipy.linalg.cho_solve((L, True), y * m) * m
        return inv_k, beta

    inv_k, beta = jax.vmap(one, in_axes=(0, 1))(chol, data.targets)
    return posterior_from_weights(data.inputs, beta, inv_k, hyper)


def posterior_from_weights(
    inputs: jnp.ndarray, beta: jnp.ndarray, inv_k: jnp.ndarray, hyper: GPHyperparameters
) -> GPPosterior:
    """A :class:`~simpilco.engine.kernel.GPPosterior` from its weights ``beta`` and the matrix
    ``inv_k`` (exact: ``(K + sigma^2 I)^{-1}``; FITC: ``K_mm^{-1} - Q^{-1}``), with the pair
    weights ``beta_a beta_b^T - [a = b] inv_k_a`` of the predictive covariance."""
    pa, pb = output_pairs(beta.shape[0])
    same = jnp.asarray(pa == pb, dtype=beta.dtype)[:, None, None]
    pair_weights = beta[pa][:, :, None] * beta[pb][:, None, :] - same * inv_k[pa]
    return GPPosterior(
        inputs, beta, inv_k, pair_weights, hyper.log_lengthscales, hyper.log_signal_std
    )


def posterior(data: GPData, hyper: GPHyperparameters) -> GPPosterior:
    """Factorise ``K + sigma^2 I`` per output and return the
    :class:`~simpilco.engine.kernel.GPPosterior`.

    If a Cholesky factorisation fails, jitter is added to the diagonal
    (``1e-10`` times the largest signal variance, growing tenfold up to
    six times) and a ``RuntimeWarning`` says how much was needed.
    """
    scale = float(jnp.exp(2.0 * hyper.log_signal_std).max())
    jitter = 0.0
    for attempt in range(7):
        chol = _cholesky_factors(data, hyper, jnp.asarray(jitter))
        if bool(jnp.all(jnp.isfinite(chol))):
            break
        jitter = scale * 1e-10 * 10.0**attempt
    else:
        raise np.linalg.LinAlgError("GP kernel matrix is not positive definite even with jitter")
    if jitter > 0.0:
        warnings.warn(
            f"GP Cholesky factorisation failed; added jitter {jitter:.3g} to the diagonal",
            RuntimeWarning,
            stacklevel=2,
        )
    return _posterior_from_cholesky(data, hyper, chol)


def fit_gp(
    inputs,
    targets,
    *,
    restarts: int = 2,
    seed: int = 0,
    max_iter: int = 300,
    pad_to: int | None = None,
    start: GPHyperparameters | None = None,
) -> GPFit:
    """Fit ``E`` independent GPs by penalised evidence maximisation.

    Args:
        inputs: ``(n, D)`` training inputs.
        targets: ``(n, E)`` (or ``(n,)``) training targets.
        restarts: number of extra random starts besides PILCO's default
            start (and ``start``, if given); each perturbs the default's
            log-hyperparameters by standard normal noise.
        seed: seed of the restarts' perturbations.
        max_iter: L-BFGS iterations per start.
        pad_to: pad the data to this many rows (avoids recompilation).
        start: an extra start, e.g. the previous iteration's optimum.

    Returns:
        :class:`GPFit` holding the best hyperparameters of all starts,
        per output.

    Example:
        >>> import numpy as np
        >>> X = np.linspace(0, 1, 20)[:, None]
        >>> fit = fit_gp(X, np.sin(6 * X))
        >>> mean, var = predict(fit.posterior, X[:3])
    """
    data = make_data(inputs, targets, pad_to)
    base = initial_hyperparameters(data)
    starts = [base] if start is None else [start, base]
    rng = np.random.default_rng(seed)
    for _ in range(restarts):
        starts.append(
            jax.tree_util.tree_map(lambda leaf: leaf + rng.standard_normal(leaf.shape), base)
        )
    best, objectives, chosen = optimise_hyperparameters(data, starts, max_iter=max_iter)
    post = posterior(data, best)
    lml = np.asarray(log_marginal_likelihood(data, best))
    return GPFit(best, post, lml, objectives, chosen)


@jax.jit
def predict(post: GPPosterior, points: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Posterior mean and latent variance at deterministic points.

    Args:
        post: a :class:`~simpilco.engine.kernel.GPPosterior`.
        points: ``(m, D)`` test inputs.

    Returns:
        ``(mean, var)``, each ``(m, E)``: eq. 3.11 and 3.12 (no noise added).
    """
    k_star = jax.vmap(kernel_matrix, in_axes=(None, None, 0, 0))(
        post.inputs, points, post.log_lengthscales, post.log_signal_std
    )  # (E, n, m)
    mean = jnp.einsum("en,enm->me", post.beta, k_star)
    reduction = jnp.einsum("enm,enk,ekm->me", k_star, post.inv_k, k_star)
    var = jnp.exp(2.0 * post.log_signal_std)[None, :] - reduction
    return mean, jnp.maximum(var, 0.0)
