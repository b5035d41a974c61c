"""The GP dynamics model: scikit-learn cross-check, padding, degenerate data,
restarts that keep the best optimum, jitter on Cholesky failure."""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    GPHyperparameters,
    fit_gp,
    gp_moments,
    log_marginal_likelihood,
    make_data,
    noise_variance,
    optimise_hyperparameters,
    posterior,
    predict,
)
from simpilco.engine.gp_training import training_objective

_gp_moments = jax.jit(gp_moments)


def _data(seed: int, n: int, D: int, E: int):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, D)) * rng.uniform(0.5, 2.0, D)
    W = rng.standard_normal((D, E))
    Y = np.sin(X @ W) + 0.1 * rng.standard_normal((n, E))
    return rng, X, Y


def _hyper(rng, D: int, E: int) -> GPHyperparameters:
    return GPHyperparameters(
        jnp.asarray(np.log(rng.uniform(0.4, 2.5, (E, D)))),
        jnp.asarray(np.log(rng.uniform(0.3, 2.0, E))),
        jnp.asarray(np.log(rng.uniform(0.02, 0.4, E))),
    )


def _sklearn_gp(X, y, log_l, log_sf, noise_var):
    kernel = ConstantKernel(float(np.exp(2.0 * log_sf)), "fixed") * RBF(
        np.exp(np.asarray(log_l)), "fixed"
    ) + WhiteKernel(float(noise_var), "fixed")
    return GaussianProcessRegressor(kernel, alpha=0.0, optimizer=None, normalize_y=False).fit(X, y)


# (seed, n, D, E)
SKLEARN_CASES = [(0, 12, 1, 1), (1, 30, 3, 2), (2, 45, 5, 3), (3, 25, 6, 4)]


@pytest.mark.parametrize("seed,n,D,E", SKLEARN_CASES)
def test_posterior_matches_sklearn(seed, n, D, E):
    """Mean, latent variance and log marginal likelihood equal scikit-learn's
    GaussianProcessRegressor with the same fixed kernel, output by output.

    sklearn's predictive std includes the WhiteKernel noise; it is removed
    (var_latent = std^2 - sigma^2) to compare with our latent variance.
    """
    rng, X, Y = _data(seed, n, D, E)
    hyper = _hyper(rng, D, E)
    data = make_data(X, Y)
    post = posterior(data, hyper)
    Xs = np.concatenate([rng.standard_normal((20, D)) * 1.5, X[:3]])
    mean, var = predict(post, jnp.asarray(Xs))
    lml = np.asarray(log_marginal_likelihood(data, hyper))
    noise = np.asarray(noise_variance(hyper))
    for a in range(E):
        gpr = _sklearn_gp(X, Y[:, a], hyper.log_lengthscales[a], hyper.log_signal_std[a], noise[a])
        m_sk, s_sk = gpr.predict(Xs, return_std=True)
        sf2 = float(np.exp(2.0 * hyper.log_signal_std[a]))
        np.testing.assert_allclose(np.asarray(mean[:, a]), m_sk, rtol=1e-8, atol=1e-10 * sf2)
        np.testing.assert_allclose(
            np.asarray(var[:, a]), s_sk**2 - noise[a], rtol=1e-7, atol=1e-9 * sf2
        )
        np.testing.assert_allclose(lml[a], gpr.log_marginal_likelihood_value_, rtol=1e-10)
        theta = gpr.kernel_.theta  # all fixed: empty, the value at the kernel's own settings
        np.testing.assert_allclose(lml[a], gpr.log_marginal_likelihood(theta), rtol=1e-10)


@pytest.mark.parametrize("seed,n,D,E", SKLEARN_CASES[2:3])
def test_padding_changes_nothing(seed, n, D, E):
    """Zero-padded data (mask 0) gives the same prediction, likelihood,
    training objective and Gaussian-input moments as the unpadded data."""
    rng, X, Y = _data(seed, n, D, E)
    hyper = _hyper(rng, D, E)
    plain, padded = make_data(X, Y), make_data(X, Y, pad_to=n + 7)
    assert padded.inputs.shape == (n + 7, D) and float(padded.mask.sum()) == n
    p0, p1 = posterior(plain, hyper), posterior(padded, hyper)
    Xs = jnp.asarray(rng.standard_normal((15, D)))
    for a, b in zip(predict(p0, Xs), predict(p1, Xs), strict=True):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(
        log_marginal_likelihood(padded, hyper), log_marginal_likelihood(plain, hyper), rtol=1e-12
    )
    np.testing.assert_allclose(
        training_objective(padded, hyper), training_objective(plain, hyper), rtol=1e-12
    )
    m, S = jnp.asarray(X[0]), jnp.eye(D) * 0.3
    for a, b in zip(_gp_moments(p0, m, S), _gp_moments(p1, m, S), strict=True):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-9, atol=1e-12)


def _assert_all_finite(fit, D: int):
    post = fit.posterior
    for name, leaf in post._asdict().items():
        assert np.all(np.isfinite(np.asarray(leaf))), f"posterior.{name} not finite"
    for name, leaf in fit.hyperparameters._asdict().items():
        assert np.all(np.isfinite(np.asarray(leaf))), f"hyperparameters.{name} not finite"
    assert np.all(np.isfinite(fit.log_likelihood))
    Xs = jnp.asarray(np.random.default_rng(0).standard_normal((7, D)))
    mean, var = predict(post, Xs)
    assert np.all(np.isfinite(np.asarray(mean))) and np.all(np.isfinite(np.asarray(var)))
    assert np.all(np.asarray(var) >= 0.0)
    mm = _gp_moments(post, jnp.zeros(D), 0.5 * jnp.eye(D))
    for name, leaf in mm._asdict().items():
        assert np.all(np.isfinite(np.asarray(leaf))), f"gp_moments.{name} not finite"


def _degenerate(kind: str):
    rng = np.random.default_rng(5)
    if kind == "duplicated-inputs":
        X = np.repeat(rng.standard_normal((5, 2)), 3, axis=0)
        Y = np.sin(X) + 0.01 * rng.standard_normal(X.shape)
    elif kind == "exact-duplicates":
        X = np.repeat(rng.standard_normal((5, 2)), 3, axis=0)
        Y = np.repeat(rng.standard_normal((5, 2)), 3, axis=0)
    elif kind == "constant-targets":
        X = rng.standard_normal((12, 2))
        Y = np.full((12, 2), 0.7)
    elif kind == "zero-targets":
        X = rng.standard_normal((12, 2))
        Y = np.zeros((12, 2))
    elif kind == "single-point":
        X = rng.standard_normal((1, 2))
        Y = rng.standard_normal((1, 2))
    elif kind == "constant-input-column":
        X = np.stack([rng.standard_normal(12), np.full(12, 0.3)], axis=1)
        Y = np.sin(X)
    else:  # pragma: no cover
        raise ValueError(kind)
    return X, Y


DEGENERATE = [
    "duplicated-inputs",
    "exact-duplicates",
    "constant-targets",
    "zero-targets",
    "single-point",
    "constant-input-column",
]


@pytest.mark.parametrize("pad_to", [None, 16], ids=["unpadded", "padded"])
@pytest.mark.parametrize("kind", DEGENERATE)
def test_degenerate_data_neither_raises_nor_returns_nan(kind, pad_to):
    """fit_gp on degenerate data: the fit, posterior, predict and gp_moments are finite."""
    X, Y = _degenerate(kind)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # jitter warnings are allowed
        fit = fit_gp(X, Y, restarts=1, max_iter=60, pad_to=pad_to)
    _assert_all_finite(fit, X.shape[1])


# ----------------------------------------------------------------------------- restarts


@pytest.fixture(scope="module")
def restart_problem():
    """Data, a fitted optimum ``good`` and a far-away start ``bad``."""
    _, X, Y = _data(7, 40, 3, 2)
    data = make_data(X, Y)
    fit = fit_gp(X, Y, restarts=0, max_iter=500)
    good = fit.hyperparameters
    bad = GPHyperparameters(
        good.log_lengthscales + 2.5, good.log_signal_std - 2.0, good.log_noise_std + 2.0
    )
    return data, good, bad


def _mix(first: GPHyperparameters, second: GPHyperparameters) -> GPHyperparameters:
    """Output 0 from ``first``, output 1 from ``second``."""
    return GPHyperparameters(*(jnp.stack([f[0], s[1]]) for f, s in zip(first, second, strict=True)))


def _assert_hyper_close(a: GPHyperparameters, b: GPHyperparameters, atol: float):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=atol)


@pytest.mark.parametrize(
    "order,expected",
    [("good-bad", [0, 0]), ("bad-good", [1, 1]), ("mixed", [0, 1])],
)
def test_restarts_keep_the_best(restart_problem, order, expected):
    """optimise_hyperparameters keeps, per output, the restart with the lowest
    objective, wherever it is in the list (the first, the last, or a
    different one for each output), not the last one run."""
    data, good, bad = restart_problem
    starts = {
        "good-bad": [good, bad],
        "bad-good": [bad, good],
        "mixed": [_mix(good, bad), _mix(bad, good)],
    }[order]
    best, objectives, chosen = optimise_hyperparameters(data, starts, max_iter=4)
    assert objectives.shape == (2, 2)
    bad_obj = np.asarray(training_objective(data, bad))
    good_obj = np.asarray(training_objective(data, good))
    assert np.all(objectives.min(0) < objectives.max(0)), objectives
    assert np.all(objectives.max(0) > good_obj + 1.0), "bad start reached the optimum"
    assert np.all(objectives.max(0) <= bad_obj + 1e-9)
    np.testing.assert_array_equal(chosen, expected)
    np.testing.assert_allclose(training_objective(data, best), objectives.min(0), rtol=1e-12)
    np.testing.assert_allclose(objectives.min(0), good_obj, rtol=1e-6, atol=1e-6)
    _assert_hyper_close(best, good, atol=1e-3)


def test_fit_gp_returns_the_best_restart(restart_problem):
    """fit_gp's hyperparameters reach the minimum of restart_objectives per output,
    chosen_restart is its argmin, and the likelihood reported is theirs."""
    data, good, _ = restart_problem
    X, Y = np.asarray(data.inputs), np.asarray(data.targets)
    fit = fit_gp(X, Y, restarts=3, seed=1, max_iter=40)
    assert fit.restart_objectives.shape == (4, 2)
    np.testing.assert_array_equal(fit.chosen_restart, fit.restart_objectives.argmin(0))
    np.testing.assert_allclose(
        training_objective(data, fit.hyperparameters), fit.restart_objectives.min(0), rtol=1e-12
    )
    np.testing.assert_allclose(
        fit.log_likelihood, log_marginal_likelihood(data, fit.hyperparameters), rtol=1e-12
    )
    # with the optimum as an extra start (index 0) nothing worse may be returned
    again = fit_gp(X, Y, restarts=1, max_iter=5, start=good)
    assert np.all(
        np.asarray(training_objective(data, again.hyperparameters))
        <= np.asarray(training_objective(data, good)) + 1e-9
    )


# ----------------------------------------------------------------------------- jitter


def test_cholesky_failure_adds_jitter_with_a_warning():
    """K = alpha^2 * (rank-3 matrix) + 1e-8 I with alpha^2 ~ 5e8: the noise is
    below float64 resolution relative to the signal, so the plain Cholesky
    fails; posterior must add jitter, warn, and return finite factors."""
    rng = np.random.default_rng(3)
    X = np.repeat(rng.standard_normal((3, 2)), 8, axis=0)
    Y = rng.standard_normal((24, 1))
    data = make_data(X, Y)
    hyper = GPHyperparameters(jnp.zeros((1, 2)), jnp.asarray([10.0]), jnp.asarray([-30.0]))
    with pytest.warns(RuntimeWarning, match="jitter"):
        post = posterior(data, hyper)
    assert np.all(np.isfinite(np.asarray(post.inv_k)))
    assert np.all(np.isfinite(np.asarray(post.beta)))
    mean, var = predict(post, jnp.asarray(X[:3]))
    assert np.all(np.isfinite(np.asarray(mean))) and np.all(np.isfinite(np.asarray(var)))


def test_no_warning_when_cholesky_succeeds():
    _, X, Y = _data(1, 30, 3, 2)
    rng = np.random.default_rng(1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        posterior(make_data(X, Y), _hyper(rng, 3, 2))
