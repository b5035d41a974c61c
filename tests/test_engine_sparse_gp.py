"""The FITC sparse GP: against the dense FITC formulas, the exact GP, Monte
Carlo (its moment matching) and finite differences (its likelihood gradient)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from gradient_check import assert_matches_central_differences
from test_engine_moments import (
    assert_moments_match_mc,
    mc_moments,
    predict_chunked,
    random_cov,
    random_hyperparameters,
    random_training_set,
    sample_gaussian,
)

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    fit_gp,
    fit_inducing_inputs,
    fitc_negative_log_likelihood,
    fitc_posterior,
    gp_moments,
    initial_inducing_inputs,
    log_marginal_likelihood,
    make_data,
    noise_variance,
    posterior,
    predict,
    select_inducing_inputs,
)
from simpilco.engine.sparse_gp import INDUCING_JITTER


def _se(x1, x2, log_l, log_sf):
    d = (((x1[:, None, :] - x2[None, :, :]) / np.exp(log_l)) ** 2).sum(-1)
    return np.exp(2.0 * log_sf - 0.5 * d)


def _dense_fitc(X, y, Z, Xs, log_l, log_sf, noise_var):
    """FITC written out densely (Quinonero-Candela & Rasmussen 2005, eq. 24):
    ``C = Q_nn + diag(K_nn - Q_nn) + sigma^2 I``; mean ``Q_sn C^{-1} y``,
    variance ``k_ss - Q_sn C^{-1} Q_ns``; NLL of ``y ~ N(0, C)``."""
    sf2 = np.exp(2.0 * log_sf)
    K_mm = _se(Z, Z, log_l, log_sf) + INDUCING_JITTER * sf2 * np.eye(len(Z))
    K_mn = _se(Z, X, log_l, log_sf)
    K_ms = _se(Z, Xs, log_l, log_sf)
    Q_nn = K_mn.T @ np.linalg.solve(K_mm, K_mn)
    C = Q_nn + np.diag(sf2 - np.diag(Q_nn) + noise_var)
    Q_sn = K_ms.T @ np.linalg.solve(K_mm, K_mn)
    mean = Q_sn @ np.linalg.solve(C, y)
    var = sf2 - np.einsum("sn,ns->s", Q_sn, np.linalg.solve(C, Q_sn.T))
    nll = -scipy.stats.multivariate_normal(np.zeros(len(y)), C).logpdf(y)
    return mean, var, nll


# (seed, D, E, n, M)
CASES = [(0, 2, 1, 40, 8), (1, 4, 3, 60, 15), (2, 6, 4, 80, 20)]


def _case(seed, D, E, n, M):
    rng = np.random.default_rng(seed)
    X, Y, scales = random_training_set(rng, D, E, n)
    hyper = random_hyperparameters(rng, scales, E)
    Z = np.asarray(initial_inducing_inputs(X, M, seed)) + 0.1 * rng.standard_normal((M, D))
    return rng, X, Y, scales, hyper, jnp.asarray(Z)


@pytest.mark.parametrize("seed,D,E,n,M", CASES)
def test_fitc_posterior_and_likelihood_match_the_dense_formulas(seed, D, E, n, M):
    """Posterior mean, latent variance and NLL equal the dense FITC formulas,
    also with the data padded (padding must change nothing)."""
    rng, X, Y, scales, hyper, Z = _case(seed, D, E, n, M)
    Xs = rng.standard_normal((15, D)) * scales
    noise = np.asarray(noise_variance(hyper))
    for pad in (None, n + 13):
        data = make_data(X, Y, pad_to=pad)
        mean, var = predict(fitc_posterior(data, hyper, Z), jnp.asarray(Xs))
        nll = np.asarray(fitc_negative_log_likelihood(data, hyper, Z))
        for a in range(E):
            log_l = np.asarray(hyper.log_lengthscales[a])
            log_sf = float(hyper.log_signal_std[a])
            m_d, v_d, nll_d = _dense_fitc(X, Y[:, a], np.asarray(Z), Xs, log_l, log_sf, noise[a])
            sf2 = np.exp(2.0 * log_sf)
            np.testing.assert_allclose(np.asarray(mean[:, a]), m_d, rtol=1e-7, atol=1e-9 * sf2)
            np.testing.assert_allclose(np.asarray(var[:, a]), v_d, rtol=1e-7, atol=1e-9 * sf2)
            np.testing.assert_allclose(nll[a], nll_d, rtol=1e-9)


def test_fitc_on_every_training_input_is_the_exact_gp():
    """With ``Z = X``, ``Q_nn = K_nn`` up to the jitter ``eps = 1e-6 alpha^2`` on
    ``K_mm``, which moves the effective noise by ``O(eps)``: relative to a
    noise variance of at least ``4e-4 alpha^2`` here, an error of at most
    ``eps alpha^2 / sigma^2 = 2.5e-3``. A FITC formula with a wrong weight
    would be off by O(1)."""
    rng = np.random.default_rng(7)
    X, Y, scales = random_training_set(rng, 3, 2, 30)
    hyper = random_hyperparameters(rng, scales, 2)
    data = make_data(X, Y)
    Xs = jnp.asarray(rng.standard_normal((20, 3)) * scales)
    m_exact, v_exact = predict(posterior(data, hyper), Xs)
    m_fitc, v_fitc = predict(fitc_posterior(data, hyper, jnp.asarray(X)), Xs)
    sf2 = np.exp(2.0 * np.asarray(hyper.log_signal_std))
    assert np.all(np.asarray(noise_variance(hyper)) / sf2 >= 4e-4)
    assert np.all(np.abs(np.asarray(m_fitc - m_exact)) <= 2.5e-3 * np.sqrt(sf2))
    assert np.all(np.abs(np.asarray(v_fitc - v_exact)) <= 2.5e-3 * sf2)
    np.testing.assert_allclose(
        -np.asarray(fitc_negative_log_likelihood(data, hyper, jnp.asarray(X))),
        np.asarray(log_marginal_likelihood(data, hyper)),
        rtol=2.5e-3,
    )


@pytest.mark.parametrize("seed,D,E,n,M", CASES[1:])
def test_sparse_moment_matching_matches_monte_carlo(seed, D, E, n, M):
    """gp_moments on a FITC posterior: exact mean, covariance (with the FITC
    model variance) and input-output covariance, against 2e5 samples."""
    rng, X, Y, scales, hyper, Z = _case(seed, D, E, n, M)
    post = fitc_posterior(make_data(X, Y), hyper, Z)
    lengths = np.exp(np.asarray(hyper.log_lengthscales)).mean(0)
    mean = X[rng.integers(n)] + 0.3 * lengths * rng.standard_normal(D)
    cov = random_cov(rng, lengths, spread=0.7)
    mm = jax.jit(gp_moments)(post, jnp.asarray(mean), jnp.asarray(cov))
    x = sample_gaussian(rng, mean, cov)
    f_mean, f_var = predict_chunked(post, x)
    assert_moments_match_mc(mm, cov, mc_moments(x, f_mean, model_var=f_var))


def test_likelihood_gradient_in_the_inducing_inputs_matches_finite_differences():
    rng, X, Y, _, hyper, Z = _case(*CASES[1])
    data = make_data(X, Y, pad_to=70)

    def value(z):
        return fitc_negative_log_likelihood(data, hyper, z).sum()

    grad = jax.grad(value)(Z)
    assert_matches_central_differences(value, Z, grad, n_checks=12, seed=3)


def test_fitting_the_inducing_inputs_approaches_the_exact_gp():
    """On 300 points of a smooth 2-D function, 16 inducing inputs: fitting
    them improves the FITC likelihood on the random start and brings the
    posterior mean within 15 % of the targets' spread of the exact GP's,
    where the random start is off by more than 30 %."""
    rng = np.random.default_rng(11)
    X = rng.uniform(-2.0, 2.0, (300, 2))
    y = np.sin(1.5 * X[:, :1]) * np.cos(X[:, 1:]) + 0.05 * rng.standard_normal((300, 1))
    data = make_data(X, y, pad_to=320)
    hyper = fit_gp(X, y, restarts=0, max_iter=100).hyperparameters
    start = initial_inducing_inputs(X, 16, seed=0)
    fit = fit_inducing_inputs(data, hyper, start, max_iter=150)
    start_nll = float(fitc_negative_log_likelihood(data, hyper, start).sum())
    assert fit.negative_log_likelihood.sum() < start_nll
    assert fit.inducing.shape == (16, 2) and fit.iterations > 0
    Xs = jnp.asarray(rng.uniform(-1.8, 1.8, (200, 2)))
    m_exact, _ = predict(posterior(data, hyper), Xs)
    spread = float(np.std(y))

    def error(post):
        return float(jnp.max(jnp.abs(predict(post, Xs)[0] - m_exact))) / spread

    assert error(fitc_posterior(data, hyper, start)) > 0.3
    assert error(fit.posterior) < 0.15


def test_initial_inducing_inputs_are_distinct_training_inputs():
    X = np.arange(20.0).reshape(10, 2)
    Z = np.asarray(initial_inducing_inputs(X, 4, seed=1))
    assert len({tuple(row) for row in Z}) == 4
    assert all(any(np.array_equal(z, x) for x in X) for z in Z)
    with pytest.raises(ValueError, match="n_inducing"):
        initial_inducing_inputs(X, 11, seed=1)


def test_selected_inducing_inputs_cover_the_data_better_than_random_subsets():
    """Farthest-point selection: distinct training inputs, the latest among them,
    deterministic, and a covering radius (the largest lengthscale-scaled
    distance from a training input to its nearest inducing input) no larger
    than that of any of 20 random subsets of the same size."""
    rng, X, Y, _, hyper, _ = _case(*CASES[2])
    scale = np.exp(np.asarray(hyper.log_lengthscales).mean(0))

    def radius(Z):
        d = (((X[:, None, :] - np.asarray(Z)[None, :, :]) / scale) ** 2).sum(-1)
        return float(np.sqrt(d.min(1).max()))

    Z = np.asarray(select_inducing_inputs(X, 20, hyper))
    assert len({tuple(z) for z in Z}) == 20
    assert all(any(np.array_equal(z, x) for x in X) for z in Z)
    assert any(np.array_equal(z, X[-1]) for z in Z)
    np.testing.assert_array_equal(Z, np.asarray(select_inducing_inputs(X, 20, hyper)))
    random_radii = [radius(initial_inducing_inputs(X, 20, seed)) for seed in range(20)]
    assert radius(Z) <= min(random_radii)
    with pytest.raises(ValueError, match="n_inducing"):
        select_inducing_inputs(X, len(X) + 1, hyper)
