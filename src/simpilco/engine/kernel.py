"""The squared-exponential kernel and the records of a GP: data, hyperparameters, posterior.

Each of ``E`` independent outputs ``a`` has the ARD kernel (thesis eq. 3.8)

.. math::  k_a(x, x') = \\alpha_a^2 \\exp\\big(-\\tfrac12 (x - x')^T \\Lambda_a^{-1} (x - x')\\big),
           \\quad \\Lambda_a = \\mathrm{diag}(\\ell_{a,1}^2, \\dots, \\ell_{a,D}^2),

and Gaussian noise of variance ``sigma_a^2``. Hyperparameters are stored
unconstrained (logs of lengthscales, signal standard deviation and noise
standard deviation); the noise variance used everywhere is
``exp(2 log_noise_std) + NOISE_FLOOR_VARIANCE``.

Data sets can be padded to a fixed size with a mask so that the jitted
functions are not recompiled as the training set grows. The regularised
kernel matrix of one output is

.. math::  \\tilde K = (m m^T) \\odot K + \\mathrm{diag}\\big(m \\sigma^2 + (1 - m)\\big),

``m`` the mask: a padded point is uncorrelated with every other, has unit
variance and, its target zeroed, gets zero weight in ``beta``, zero rows
in the inverse kernel matrix and contributes nothing to the likelihood.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

__all__ = [
    "NOISE_FLOOR_VARIANCE",
    "GPData",
    "GPHyperparameters",
    "GPPosterior",
    "make_data",
    "noise_variance",
    "kernel_matrix",
    "regularised_kernel",
    "output_pairs",
]

NOISE_FLOOR_VARIANCE = 1e-8
"""Smallest noise variance any output can have (keeps ``K + sigma^2 I`` factorisable)."""


class GPData(NamedTuple):
    """Training data, possibly padded.

    Attributes:
        inputs: ``(n, D)`` training inputs.
        targets: ``(n, E)`` training targets.
        mask: ``(n,)`` 1.0 for a real point, 0.0 for padding.
    """

    inputs: jnp.ndarray
    targets: jnp.ndarray
    mask: jnp.ndarray


class GPHyperparameters(NamedTuple):
    """Unconstrained hyperparameters of ``E`` independent GPs on ``D`` inputs.

    Attributes:
        log_lengthscales: ``(E, D)``.
        log_signal_std: ``(E,)`` log of ``alpha``.
        log_noise_std: ``(E,)``; see :func:`noise_variance` for the constrained view.
    """

    log_lengthscales: jnp.ndarray
    log_signal_std: jnp.ndarray
    log_noise_std: jnp.ndarray


class GPPosterior(NamedTuple):
    """Everything prediction and moment matching need, as arrays.

    Attributes:
        inputs: ``(n, D)`` training inputs (padding included).
        beta: ``(E, n)`` weights ``(K_a + sigma_a^2 I)^{-1} y_a`` (zero on padding).
        inv_k: ``(E, n, n)`` ``(K_a + sigma_a^2 I)^{-1}`` (zero rows/columns on padding).
        pair_weights: ``(P, n, n)`` for the output pairs of :func:`output_pairs`:
            ``beta_a beta_b^T - [a == b] inv_k_a``, the matrix that weighs the
            kernel products in the predictive covariance.
        log_lengthscales: ``(E, D)``.
        log_signal_std: ``(E,)``.
    """

    inputs: jnp.ndarray
    beta: jnp.ndarray
    inv_k: jnp.ndarray
    pair_weights: jnp.ndarray
    log_lengthscales: jnp.ndarray
    log_signal_std: jnp.ndarray


def output_pairs(n_outputs: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays ``(a, b)`` of the ``E(E+1)/2`` output pairs with ``a <= b``."""
    a, b = np.triu_indices(n_outputs)
    return a, b


def make_data(inputs, targets, pad_to: int | None = None) -> GPData:
    """Build (and optionally zero-pad to ``pad_to`` rows) a :class:`GPData`."""
    inputs = jnp.asarray(inputs, dtype=jnp.float64)
    targets = jnp.asarray(targets, dtype=jnp.float64)
    if targets.ndim == 1:
        targets = targets[:, None]
    n = inputs.shape[0]
    if inputs.ndim != 2 or targets.shape[0] != n:
        raise ValueError(
            f"inputs must be (n, D) and targets (n, E) with the same n; got "
            f"{inputs.shape} and {targets.shape}"
        )
    size = n if pad_to is None else pad_to
    if size < n:
        raise ValueError(f"pad_to must be >= the number of points {n}, got {pad_to}")
    pad = size - n
    mask = jnp.concatenate([jnp.ones(n), jnp.zeros(pad)])
    inputs = jnp.concatenate([inputs, jnp.zeros((pad, inputs.shape[1]))])
    targets = jnp.concatenate([targets, jnp.zeros((pad, targets.shape[1]))])
    return GPData(inputs, targets, mask)


def noise_variance(hyper: GPHyperparameters) -> jnp.ndarray:
    """Constrained noise variance ``exp(2 log_noise_std) + NOISE_FLOOR_VARIANCE``."""
    return jnp.exp(2.0 * hyper.log_noise_std) + NOISE_FLOOR_VARIANCE


def _scaled_sq_dist(x1: jnp.ndarray, x2: jnp.ndarray, lengthscales: jnp.ndarray) -> jnp.ndarray:
    a = x1 / lengthscales
    b = x2 / lengthscales
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return jnp.maximum(d, 0.0)


def kernel_matrix(x1, x2, log_lengthscales, log_signal_std):
    """Squared-exponential kernel matrix ``k(x1_i, x2_j)`` (eq. 3.8) of one output."""
    d = _scaled_sq_dist(x1, x2, jnp.exp(log_lengthscales))
    return jnp.exp(2.0 * log_signal_std - 0.5 * d)


def regularised_kernel(data: GPData, log_l, log_sf, noise_var):
    """``mask mask^T * K + diag(mask * sigma^2 + (1 - mask))`` for one output (module docstring)."""
    m = data.mask
    K = kernel_matrix(data.inputs, data.inputs, log_l, log_sf) * (m[:, None] * m[None, :])
    return K + jnp.diag(m * noise_var + (1.0 - m))
