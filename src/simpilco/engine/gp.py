"""Independent squared-exponential GPs, one per output, with PILCO's safeguards.

Each output ``a`` has the ARD kernel (thesis eq. 3.8)

.. math::  k_a(x, x') = \\alpha_a^2 \\exp\\big(-\\tfrac12 (x - x')^T \\Lambda_a^{-1} (x - x')\\big),
           \\quad \\Lambda_a = \\mathrm{diag}(\\ell_{a,1}^2, \\dots, \\ell_{a,D}^2),

and Gaussian noise of variance ``sigma_a^2``. The posterior mean and
variance at a point are (thesis eq. 3.11-3.12)
``m(x) = k_*^T beta``, ``beta = (K + sigma^2 I)^{-1} y`` and
``var(x) = alpha^2 - k_*^T (K + sigma^2 I)^{-1} k_*``.

Hyperparameters are stored unconstrained (logs of lengthscales, signal
standard deviation and noise standard deviation); the noise variance used
everywhere is ``exp(2 log_noise_std) + NOISE_FLOOR_VARIANCE``. Evidence
maximisation adds the penalty of PILCO's ``hypCurb.m``

.. math::  \\sum_a \\Big(\\frac{\\log\\alpha_a - \\log\\sigma_a}{\\log 1000}\\Big)^{30}
         + \\sum_{a,d} \\Big(\\frac{\\log\\ell_{a,d} - \\log \\mathrm{std}(X_d)}
                            {\\log 100}\\Big)^{30},

which is flat inside a signal-to-noise ratio of 1000 and lengthscales
within a factor 100 of the data spread, and a wall outside.

Data sets can be padded to a fixed size with a mask so that the jitted
functions are not recompiled as the training set grows: a padded point
has zero weight in ``beta``, zero rows in the inverse kernel matrix and
contributes nothing to the likelihood.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from jax.flatten_util import ravel_pytree

__all__ = [
    "NOISE_FLOOR_VARIANCE",
    "GPData",
    "GPHyperparameters",
    "GPPosterior",
    "GPFit",
    "make_data",
    "noise_variance",
    "initial_hyperparameters",
    "kernel_matrix",
    "log_marginal_likelihood",
    "training_objective",
    "optimise_hyperparameters",
    "posterior",
    "posterior_from_weights",
    "fit_gp",
    "predict",
    "output_pairs",
]

NOISE_FLOOR_VARIANCE = 1e-8
"""Smallest noise variance any output can have (keeps ``K + sigma^2 I`` factorisable)."""

_SNR_BOUND = 1000.0
_LENGTHSCALE_RATIO_BOUND = 100.0
_PENALTY_POWER = 30
_SPREAD_FLOOR = 1e-6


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


def _masked_spread(values: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    n = jnp.maximum(mask.sum(), 1.0)
    mean = (values * mask[:, None]).sum(0) / n
    var = (((values - mean) ** 2) * mask[:, None]).sum(0) / jnp.maximum(n - 1.0, 1.0)
    return jnp.sqrt(var)


def initial_hyperparameters(data: GPData) -> GPHyperparameters:
    """PILCO's start: ``l = std(X)``, ``alpha = std(y)``, ``sigma = std(y) / 10``."""
    x_std = jnp.maximum(_masked_spread(data.inputs, data.mask), _SPREAD_FLOOR)
    y_std = jnp.maximum(_masked_spread(data.targets, data.mask), 1e-3)
    E = data.targets.shape[1]
    return GPHyperparameters(
        jnp.tile(jnp.log(x_std), (E, 1)), jnp.log(y_std), jnp.log(y_std / 10.0)
    )


def _scaled_sq_dist(x1: jnp.ndarray, x2: jnp.ndarray, lengthscales: jnp.ndarray) -> jnp.ndarray:
    a = x1 / lengthscales
    b = x2 / lengthscales
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return jnp.maximum(d, 0.0)


def kernel_matrix(x1, x2, log_lengthscales, log_signal_std):
    """Squared-exponential kernel matrix ``k(x1_i, x2_j)`` (eq. 3.8) of one output."""
    d = _scaled_sq_dist(x1, x2, jnp.exp(log_lengthscales))
    return jnp.exp(2.0 * log_signal_std - 0.5 * d)


def _regularised_kernel(data: GPData, log_l, log_sf, noise_var):
    """``mask mask^T * K + diag(mask * sigma^2 + (1 - mask))`` for one output."""
    m = data.mask
    K = kernel_matrix(data.inputs, data.inputs, log_l, log_sf) * (m[:, None] * m[None, :])
    return K + jnp.diag(m * noise_var + (1.0 - m))


def _nll_one(data: GPData, y, log_l, log_sf, noise_var):
    K = _regularised_kernel(data, log_l, log_sf, noise_var)
    L = jnp.linalg.cholesky(K)
    y = y * data.mask
    alpha = jax.scipy.linalg.cho_solve((L, True), y)
    n = data.mask.sum()
    return 0.5 * y @ alpha + jnp.log(jnp.diag(L)).sum() + 0.5 * n * jnp.log(2.0 * jnp.pi)


@jax.jit
def log_marginal_likelihood(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    """``(E,)`` log marginal likelihood ``log p(y_a | X, theta_a)`` of each output."""
    nll = jax.vmap(_nll_one, in_axes=(None, 1, 0, 0, 0))(
        data, data.targets, hyper.log_lengthscales, hyper.log_signal_std, noise_variance(hyper)
    )
    return -nll


def _penalty(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    x_std = jnp.maximum(_masked_spread(data.inputs, data.mask), _SPREAD_FLOOR)
    log_noise = 0.5 * jnp.log(noise_variance(hyper))
    snr = ((hyper.log_signal_std - log_noise) / jnp.log(_SNR_BOUND)) ** _PENALTY_POWER
    ls = (
        (hyper.log_lengthscales - jnp.log(x_std)[None, :]) / jnp.log(_LENGTHSCALE_RATIO_BOUND)
    ) ** _PENALTY_POWER
    return snr + ls.sum(1)


@jax.jit
def training_objective(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    """``(E,)`` penalised negative log marginal likelihood, the quantity minimised."""
    return -log_marginal_likelihood(data, hyper) + _penalty(data, hyper)


@jax.jit
def _objective_and_grad(flat, data, unravel_template):
    def total(f):
        hyper = unravel_template(f)
        return training_objective(data, hyper).sum()

    value, grad = jax.value_and_grad(total)(flat)
    return value, grad


def optimise_hyperparameters(
    data: GPData, starts: list[GPHyperparameters], max_iter: int = 300
) -> tuple[GPHyperparameters, np.ndarray, np.ndarray]:
    """Minimise :func:`training_objective` from each start and keep the best per output.

    The outputs are independent, so their objectives are summed and
    optimised together by L-BFGS; afterwards each output takes the
    hyperparameters of the restart that reached its lowest objective.
    A start whose objective is not finite is skipped.

    Returns:
        ``(best, objectives, chosen)``: the best hyperparameters, the
        ``(R, E)`` objectives reached by every start and the ``(E,)``
        index of the start kept for each output.
    """
    finals, objectives = [], []
    for start in starts:
        flat0, unravel = ravel_pytree(start)

        def fun(f, unravel=unravel):
            value, grad = _objective_and_grad(jnp.asarray(f), data, _Unravel(unravel))
            value = float(value)
            if not np.isfinite(value):
                return 1e300, np.zeros_like(f)
            return value, np.asarray(grad, dtype=np.float64)

        x0 = np.asarray(flat0, dtype=np.float64)
        if not np.isfinite(fun(x0)[0]) or fun(x0)[0] >= 1e300:
            objectives.append(np.full(data.targets.shape[1], np.inf))
            finals.append(start)
            continue
        res = scipy.optimize.minimize(
            fun, x0, jac=True, method="L-BFGS-B", options={"maxiter": max_iter}
        )
        hyper = unravel(jnp.asarray(res.x))
        finals.append(hyper)
        obj = np.asarray(training_objective(data, hyper))
        objectives.append(np.where(np.isfinite(obj), obj, np.inf))
    objectives = np.stack(objectives)
    chosen = np.argmin(objectives, axis=0)
    stacked = jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *finals)
    E = data.targets.shape[1]
    best = jax.tree_util.tree_map(lambda leaf: leaf[chosen, jnp.arange(E)], stacked)
    return best, objectives, chosen


class _Unravel:
    """Hashable wrapper so the unravel function can be a static jit argument."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, flat):
        return self.fn(flat)

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, _Unravel)


jax.tree_util.register_static(_Unravel)


@jax.jit
def _cholesky_factors(data: GPData, hyper: GPHyperparameters, jitter: jnp.ndarray):
    def one(log_l, log_sf, noise_var):
        K = _regularised_kernel(data, log_l, log_sf, noise_var)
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
    """A :class:`GPPosterior` from its weights ``beta`` and the matrix ``inv_k``
    (exact: ``(K + sigma^2 I)^{-1}``; FITC: ``K_mm^{-1} - Q^{-1}``), with the pair weights
    ``beta_a beta_b^T - [a = b] inv_k_a`` of the predictive covariance."""
    pa, pb = output_pairs(beta.shape[0])
    same = jnp.asarray(pa == pb, dtype=beta.dtype)[:, None, None]
    pair_weights = beta[pa][:, :, None] * beta[pb][:, None, :] - same * inv_k[pa]
    return GPPosterior(
        inputs, beta, inv_k, pair_weights, hyper.log_lengthscales, hyper.log_signal_std
    )


def posterior(data: GPData, hyper: GPHyperparameters) -> GPPosterior:
    """Factorise ``K + sigma^2 I`` per output and return the :class:`GPPosterior`.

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
        post: a :class:`GPPosterior`.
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
