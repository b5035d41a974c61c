"""Moment matching against Monte Carlo.

Every exact moment-matched map ``y = h(x)``, ``x ~ N(m, S)``, is checked
against ``N = 2e5`` samples ``x_s`` drawn from the input Gaussian. Each
quantity compared is the expectation of a per-sample statistic ``g_s``:

* mean: ``g_s = y_s``;
* covariance entry ``(a, b)``: ``g_s = (y_sa - ybar_a)(y_sb - ybar_b)``
  (plus, for a GP, the model variance ``var_f[h_a(x_s)]`` when ``a = b``:
  law of total variance; the outputs are independent GPs, so there is no
  off-diagonal model covariance);
* input-output covariance ``(i, b)``: ``g_s = (x_si - xbar_i)(y_sb - ybar_b)``,
  compared with ``(S V)_{ib}``.

The Monte Carlo estimate is the sample mean ``gbar`` and its standard
error is ``SE = std(g) / sqrt(N)`` (central limit theorem, estimated
from the same samples). An exact formula must then satisfy
``|gbar - predicted| <= 5 SE + 1e-10`` for every entry: a false failure
at 5 SE has probability ~6e-7 per entry, and the 1e-10 floor only absorbs
round-off where ``SE`` is ~0. Using the sample mean inside the
covariance statistic biases it by ``O(1/N)``, far below ``SE = O(N^-1/2)``.
The samples are seeded, so the tests are reproducible.

Maps that are only approximations (the policy chain and the expected
cost of a Gaussian *state*) are checked with a looser tolerance, derived
in their docstrings.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    GPHyperparameters,
    LinearPolicy,
    RBFPolicy,
    SaturatingCost,
    augment_angles,
    cost,
    expected_cost,
    expected_cost_augmented,
    feature_moments,
    features,
    fit_gp,
    gp_mean_moments,
    gp_moments,
    make_data,
    posterior,
    predict,
    sin_moments,
    squash,
    squash_moments,
)
from simpilco.engine.policies import RBF_NOISE_STD, RBF_SIGNAL_STD, LinearParams, RBFParams

N_SAMPLES = 200_000
N_SE = 5.0
FLOOR = 1e-10

_gp_moments = jax.jit(gp_moments)
_gp_mean_moments = jax.jit(gp_mean_moments)
_predict = jax.jit(predict)


# ----------------------------------------------------------------------------- helpers


def random_cov(rng: np.random.Generator, scales: np.ndarray, spread: float) -> np.ndarray:
    """``diag(scales) (A A^T / D) diag(scales) * spread^2`` with a random ``A`` (correlated)."""
    D = scales.shape[0]
    A = rng.standard_normal((D, D))
    C = A @ A.T / D + 0.05 * np.eye(D)
    return spread**2 * scales[:, None] * C * scales[None, :]


def sample_gaussian(rng: np.random.Generator, mean, cov, n: int = N_SAMPLES) -> np.ndarray:
    L = np.linalg.cholesky(np.asarray(cov))
    return np.asarray(mean) + rng.standard_normal((n, L.shape[0])) @ L.T


def mc_moments(x: np.ndarray, y: np.ndarray, model_var: np.ndarray | None = None):
    """Monte Carlo estimates and standard errors of ``E[y]``, ``Cov[y]`` and ``Cov[x, y]``.

    Returns a dict ``name -> (estimate, standard_error)``; see the module docstring.
    """
    N = x.shape[0]
    root = np.sqrt(N)
    y_bar = y.mean(0)
    yc = y - y_bar
    xc = x - x.mean(0)
    prod = yc[:, :, None] * yc[:, None, :]
    if model_var is not None:
        E = y.shape[1]
        prod = prod + model_var[:, :, None] * np.eye(E)[None]
    cross = xc[:, :, None] * yc[:, None, :]
    return {
        "mean": (y_bar, y.std(0, ddof=1) / root),
        "cov": (prod.mean(0), prod.std(0, ddof=1) / root),
        "cross": (cross.mean(0), cross.std(0, ddof=1) / root),
    }


def assert_mc_close(name: str, estimate, se, predicted, n_se: float = N_SE, floor=FLOOR):
    """``|estimate - predicted| <= n_se * se + floor`` entrywise, with a readable message."""
    estimate = np.asarray(estimate)
    predicted = np.asarray(predicted)
    assert estimate.shape == predicted.shape, (name, estimate.shape, predicted.shape)
    assert np.all(np.isfinite(predicted)), f"{name}: non-finite prediction {predicted}"
    err = np.abs(estimate - predicted)
    bound = n_se * np.asarray(se) + floor
    worst = np.unravel_index(np.argmax(err / bound), err.shape)
    assert np.all(err <= bound), (
        f"{name}: |MC - predicted| = {err[worst]:.3g} > {bound[worst]:.3g} "
        f"({err[worst] / (bound[worst] / n_se):.1f} SE) at {worst}; "
        f"MC {estimate[worst]:.6g}, predicted {predicted[worst]:.6g}"
    )


def assert_moments_match_mc(mm, cov_in, stats, n_se: float = N_SE):
    """Check a MomentMatch (mean, cov, S @ V) against :func:`mc_moments` output."""
    assert_mc_close("mean", *stats["mean"], mm.mean, n_se)
    assert_mc_close("cov", *stats["cov"], mm.cov, n_se)
    assert_mc_close("cross-cov S V", *stats["cross"], np.asarray(cov_in) @ mm.input_output, n_se)


def predict_chunked(post, points: np.ndarray, chunk: int = 25_000):
    means, vars_ = [], []
    for start in range(0, points.shape[0], chunk):
        m, v = _predict(post, jnp.asarray(points[start : start + chunk]))
        means.append(np.asarray(m))
        vars_.append(np.asarray(v))
    return np.concatenate(means), np.concatenate(vars_)


def random_training_set(rng, D: int, E: int, n: int):
    """Inputs with per-dimension scale in [0.5, 2]; smooth targets plus noise."""
    scales = rng.uniform(0.5, 2.0, D)
    X = rng.standard_normal((n, D)) * scales
    W = rng.standard_normal((D, E)) / scales[:, None]
    Y = np.sin(X @ W) + 0.3 * np.cos(2.0 * X[:, :1]) + 0.05 * rng.standard_normal((n, E))
    return X, Y, scales


def random_hyperparameters(rng, scales: np.ndarray, E: int) -> GPHyperparameters:
    D = scales.shape[0]
    return GPHyperparameters(
        jnp.asarray(np.log(scales[None, :] * rng.uniform(0.5, 2.0, (E, D)))),
        jnp.asarray(np.log(rng.uniform(0.3, 2.0, E))),
        jnp.asarray(np.log(rng.uniform(0.02, 0.3, E))),
    )


# ----------------------------------------------------------------------------- GP

# (seed, input dim, outputs, training points, pad_to, hyperparameters by fit_gp)
GP_CASES = [
    (0, 2, 1, 20, None, False),
    (1, 3, 2, 35, None, False),
    (2, 4, 3, 50, 57, False),
    (3, 6, 4, 60, None, False),
    (4, 5, 4, 40, None, True),
]


def _random_gp_case(seed, D, E, n, pad_to, fitted):
    rng = np.random.default_rng(seed)
    X, Y, scales = random_training_set(rng, D, E, n)
    if fitted:
        fit = fit_gp(X, Y, restarts=0, max_iter=60, pad_to=pad_to)
        hyper, post = fit.hyperparameters, fit.posterior
    else:
        hyper = random_hyperparameters(rng, scales, E)
        post = posterior(make_data(X, Y, pad_to=pad_to), hyper)
    lengths = np.exp(np.asarray(hyper.log_lengthscales)).mean(0)
    mean = X[rng.integers(n)] + 0.3 * lengths * rng.standard_normal(D)
    cov = random_cov(rng, lengths, spread=rng.uniform(0.3, 1.0))
    return rng, post, mean, cov


@pytest.mark.parametrize("seed,D,E,n,pad_to,fitted", GP_CASES)
def test_gp_moments_match_monte_carlo(seed, D, E, n, pad_to, fitted):
    """gp_moments: exact mean, covariance (incl. model variance) and Cov[x, h] = S V."""
    rng, post, mean, cov = _random_gp_case(seed, D, E, n, pad_to, fitted)
    mm = _gp_moments(post, jnp.asarray(mean), jnp.asarray(cov))
    assert mm.mean.shape == (E,) and mm.cov.shape == (E, E) and mm.input_output.shape == (D, E)
    x = sample_gaussian(rng, mean, cov)
    f_mean, f_var = predict_chunked(post, x)
    stats = mc_moments(x, f_mean, model_var=f_var)
    assert_moments_match_mc(mm, cov, stats)


def test_monte_carlo_check_detects_a_missing_model_variance():
    """The GP check has power: dropping ``E_x[var_f]`` (gp_mean_moments with the
    GP's beta) must fail the 5-SE test on the covariance diagonal."""
    rng, post, mean, cov = _random_gp_case(*GP_CASES[1])
    wrong = _gp_mean_moments(
        post.inputs, post.beta, post.log_lengthscales, post.log_signal_std, mean, cov
    )
    x = sample_gaussian(rng, mean, cov)
    f_mean, f_var = predict_chunked(post, x)
    stats = mc_moments(x, f_mean, model_var=f_var)
    assert_mc_close("mean", *stats["mean"], wrong.mean)  # the mean is the same
    with pytest.raises(AssertionError):
        assert_mc_close("cov", *stats["cov"], wrong.cov)


# (seed, input dim, outputs, centres)
MEAN_CASES = [(10, 2, 1, 15), (11, 4, 2, 25), (12, 6, 3, 30)]


def rbf_mean_function(x, centres, beta, log_l, log_sf):
    """``(N, E)``: ``sum_i beta_ai alpha_a^2 exp(-|(c_i - x) / l_a|^2 / 2)`` in NumPy."""
    out = []
    for a in range(beta.shape[0]):
        lc = centres / np.exp(log_l[a])
        lx = x / np.exp(log_l[a])
        d = (lx * lx).sum(1)[:, None] + (lc * lc).sum(1)[None, :] - 2.0 * lx @ lc.T
        out.append(np.exp(2.0 * log_sf[a] - 0.5 * np.maximum(d, 0.0)) @ beta[a])
    return np.stack(out, axis=1)


@pytest.mark.parametrize("seed,D,E,N", MEAN_CASES)
def test_gp_mean_moments_match_monte_carlo(seed, D, E, N):
    """gp_mean_moments (deterministic RBF network, no model variance) is exact."""
    rng = np.random.default_rng(seed)
    scales = rng.uniform(0.5, 2.0, D)
    centres = rng.standard_normal((N, D)) * scales
    beta = rng.standard_normal((E, N))
    log_l = np.log(scales[None, :] * rng.uniform(0.5, 2.0, (E, D)))
    log_sf = np.log(rng.uniform(0.5, 2.0, E))
    mean = 0.5 * scales * rng.standard_normal(D)
    cov = random_cov(rng, np.exp(log_l).mean(0), spread=rng.uniform(0.3, 1.0))
    mm = _gp_mean_moments(*map(jnp.asarray, (centres, beta, log_l, log_sf, mean, cov)))
    x = sample_gaussian(rng, mean, cov)
    stats = mc_moments(x, rbf_mean_function(x, centres, beta, log_l, log_sf))
    assert_moments_match_mc(mm, cov, stats)


# ----------------------------------------------------------------------------- trig


@pytest.mark.parametrize("seed,D,K", [(20, 2, 3), (21, 4, 6)])
def test_sin_moments_match_monte_carlo(seed, D, K):
    """sin(A x + b) for random frequencies A, phases b and a correlated Gaussian x."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((K, D))
    phase = rng.uniform(-np.pi, np.pi, K)
    mean = rng.uniform(-2.0, 2.0, D)
    cov = random_cov(rng, np.ones(D), spread=0.8)
    mm = sin_moments(jnp.asarray(mean), jnp.asarray(cov), jnp.asarray(A), jnp.asarray(phase))
    x = sample_gaussian(rng, mean, cov)
    assert_moments_match_mc(mm, cov, mc_moments(x, np.sin(x @ A.T + phase)))


@pytest.mark.parametrize(
    "seed,D,angles,spread", [(30, 2, (1,), 0.5), (31, 4, (3,), 1.0), (32, 5, (0, 2, 3), 0.8)]
)
def test_augment_angles_match_monte_carlo(seed, D, angles, spread):
    """z = [x, sin(x_angles), cos(x_angles)]: exact moments; also the feature subset."""
    rng = np.random.default_rng(seed)
    mean = rng.uniform(-np.pi, np.pi, D)
    cov = random_cov(rng, np.ones(D), spread=spread)
    mm = augment_angles(jnp.asarray(mean), jnp.asarray(cov), angles)
    assert mm.mean.shape == (D + 2 * len(angles),)
    x = sample_gaussian(rng, mean, cov)
    a = x[:, list(angles)]
    z = np.concatenate([x, np.sin(a), np.cos(a)], axis=1)
    assert_moments_match_mc(mm, cov, mc_moments(x, z))
    # the features [x without angles, sin, cos] (the ordering the policy and GP use)
    fm = feature_moments(jnp.asarray(mean), jnp.asarray(cov), angles)
    f = np.asarray(features(jnp.asarray(x), angles))
    assert f.shape[1] == fm.mean.shape[0]
    assert_moments_match_mc(fm, cov, mc_moments(x, f))


@pytest.mark.parametrize("D,angles", [(2, (1,)), (4, (3,)), (5, (1, 3)), (5, (0, 2, 3)), (3, ())])
def test_features_are_the_state_without_its_angles_then_their_sines_then_cosines(D, angles):
    """``features`` against NumPy on a batch of shape (2, 3, D), angles in any position."""
    x = np.random.default_rng(D + len(angles)).uniform(-4.0, 4.0, (2, 3, D))
    kept = [i for i in range(D) if i not in angles]
    a = x[..., list(angles)]
    expected = np.concatenate([x[..., kept], np.sin(a), np.cos(a)], axis=-1)
    np.testing.assert_allclose(np.asarray(features(jnp.asarray(x), angles)), expected, atol=1e-15)


# ----------------------------------------------------------------------------- squash


@pytest.mark.parametrize(
    "seed,F,u_max", [(40, 1, 2.5), (41, 2, 10.0), (42, 2, 1.0)], ids=["F1", "F2", "F2-wide"]
)
def test_squash_moments_match_monte_carlo(seed, F, u_max):
    """u = u_max (9 sin z + sin 3z) / 8 elementwise, z Gaussian (correlated for F = 2)."""
    rng = np.random.default_rng(seed)
    mean = rng.uniform(-2.0, 2.0, F)
    cov = random_cov(rng, np.ones(F), spread=1.5 if seed == 42 else 0.7)
    mm = squash_moments(jnp.asarray(mean), jnp.asarray(cov), u_max)
    z = sample_gaussian(rng, mean, cov)
    u = u_max * (9.0 * np.sin(z) + np.sin(3.0 * z)) / 8.0
    np.testing.assert_allclose(np.asarray(squash(jnp.asarray(z[:100]), u_max)), u[:100], rtol=1e-12)
    assert_moments_match_mc(mm, cov, mc_moments(z, u))


# ----------------------------------------------------------------------------- policies


def _rbf_beta_numpy(params: RBFParams) -> np.ndarray:
    """The policy GP's weights (K_a + sn^2 I)^{-1} t_a, computed independently."""
    c = np.asarray(params.centres)
    out = []
    for a in range(params.targets.shape[1]):
        lc = c / np.exp(np.asarray(params.log_lengthscales[a]))
        d = ((lc[:, None, :] - lc[None, :, :]) ** 2).sum(-1)
        K = RBF_SIGNAL_STD**2 * np.exp(-0.5 * d) + RBF_NOISE_STD**2 * np.eye(c.shape[0])
        out.append(np.linalg.solve(K, np.asarray(params.targets[:, a])))
    return np.stack(out)


def _rbf_policy_case(seed, D, angles, F, N):
    rng = np.random.default_rng(seed)
    policy = RBFPolicy(D, F, u_max=3.0, angle_indices=angles, n_centres=N)
    P = policy.feature_dim
    params = RBFParams(
        jnp.asarray(rng.standard_normal((N, P))),
        jnp.asarray(0.5 * rng.standard_normal((N, F))),
        jnp.asarray(np.log(rng.uniform(0.8, 1.5, (F, P)))),
    )
    return rng, policy, params


RBF_CASES = [(50, 2, (1,), 1, 12), (51, 4, (3,), 1, 10), (52, 3, (0, 2), 2, 15)]


@pytest.mark.parametrize("seed,D,angles,F,N", RBF_CASES)
def test_rbf_policy_exact_stages_match_monte_carlo(seed, D, angles, F, N):
    """The RBF policy's exact stages, each at 5 SE.

    The policy is features -> pre-squash g (an RBF network: the policy GP's
    posterior mean) -> squash. Features of a Gaussian state are checked in
    the augmentation test and the squash in the squash test; here the
    RBF network stage is checked at a *Gaussian* feature input (where
    gp_mean_moments is exact), with the weights recomputed independently,
    after checking that this network is exactly the policy's pre-squash.
    """
    rng, policy, params = _rbf_policy_case(seed, D, angles, F, N)
    beta = _rbf_beta_numpy(params)
    log_l = np.asarray(params.log_lengthscales)
    log_sf = np.full(F, np.log(RBF_SIGNAL_STD))
    centres = np.asarray(params.centres)
    states = rng.standard_normal((5, D))
    pre = np.stack([np.asarray(policy.pre_squash(params, jnp.asarray(s))) for s in states])
    f_states = np.asarray(features(jnp.asarray(states), angles))
    np.testing.assert_allclose(
        pre, rbf_mean_function(f_states, centres, beta, log_l, log_sf), rtol=1e-8, atol=1e-10
    )
    P = policy.feature_dim
    f_mean = 0.5 * rng.standard_normal(P)
    f_cov = random_cov(rng, np.ones(P), spread=0.6)
    mm = _gp_mean_moments(*map(jnp.asarray, (centres, beta, log_l, log_sf, f_mean, f_cov)))
    f = sample_gaussian(rng, f_mean, f_cov)
    assert_moments_match_mc(
        mm, f_cov, mc_moments(f, rbf_mean_function(f, centres, beta, log_l, log_sf))
    )


@pytest.mark.parametrize("seed,D,F", [(60, 2, 1), (61, 4, 2)])
def test_linear_policy_without_angles_is_exact(seed, D, F):
    """Linear policy with no angle coordinates: u = squash(W x + b) with W x + b
    exactly Gaussian, so mean and covariance are exact and so is Cov[x, u]
    (E[x | z] is linear in z, hence Cov[x, u] = Cov[x, z] S_z^-1 Cov[z, u],
    which is what the chained V computes). 5 SE."""
    rng = np.random.default_rng(seed)
    policy = LinearPolicy(D, F, u_max=2.0)
    params = LinearParams(jnp.asarray(rng.standard_normal((F, D))), jnp.asarray(rng.normal(size=F)))
    mean = rng.standard_normal(D)
    cov = random_cov(rng, np.ones(D), spread=0.7)
    mm = policy.moments(params, jnp.asarray(mean), jnp.asarray(cov))
    x = sample_gaussian(rng, mean, cov)
    u = np.asarray(jax.vmap(policy, in_axes=(None, 0))(params, jnp.asarray(x)))
    assert_moments_match_mc(mm, cov, mc_moments(x, u))


@pytest.mark.parametrize("seed,D,F", [(64, 2, 1), (65, 4, 2)])
def test_a_policy_acting_on_a_noisy_observation_is_exact_for_a_linear_policy(seed, D, F):
    """state_control_moments with observation noise: the joint of the latent state ``x`` and
    ``u = squash(W (x + e) + b)``, ``e ~ N(0, diag(sigma^2))`` independent, against Monte
    Carlo (exact for a linear policy, so 5 SE); the noise-free joint is visibly different."""
    from simpilco.engine.propagation import state_control_moments

    rng = np.random.default_rng(seed)
    policy = LinearPolicy(D, F, u_max=2.0)
    params = LinearParams(jnp.asarray(rng.standard_normal((F, D))), jnp.asarray(rng.normal(size=F)))
    mean = rng.standard_normal(D)
    cov = random_cov(rng, np.ones(D), spread=0.4)
    noise = rng.uniform(0.3, 0.6, D) ** 2
    zeros_x, zeros_u = jnp.zeros(D), jnp.zeros(F)
    q_mean, q_cov, _ = state_control_moments(
        policy, params, jnp.asarray(mean), jnp.asarray(cov), zeros_x, zeros_u, jnp.asarray(noise)
    )
    x = sample_gaussian(rng, mean, cov)
    y = x + np.sqrt(noise) * rng.standard_normal(x.shape)
    u = np.asarray(jax.vmap(policy, in_axes=(None, 0))(params, jnp.asarray(y)))
    stats = mc_moments(x, u)
    assert_mc_close("mean", *stats["mean"], q_mean[D:], N_SE)
    assert_mc_close("cov", *stats["cov"], q_cov[D:, D:], N_SE)
    assert_mc_close("cross-cov", *stats["cross"], q_cov[:D, D:], N_SE)
    np.testing.assert_array_equal(q_cov[:D, :D], cov)
    _, plain_cov, _ = state_control_moments(
        policy, params, jnp.asarray(mean), jnp.asarray(cov), zeros_x, zeros_u
    )
    est, se = stats["cov"]
    assert np.abs(np.asarray(plain_cov[D:, D:]) - est).max() > 10 * se.max()


def _relative_errors(mm, cov, stats):
    """``(errors, standard errors)`` of mean, cov and cross-cov (MC vs ``mm``), each
    divided by the standard deviations involved: std u for the mean,
    ``sqrt(C_aa C_bb)`` for the covariance, ``sqrt(S_ii C_bb)`` for ``Cov[x, u]``."""
    u_std = np.sqrt(np.diag(stats["cov"][0]))
    x_std = np.sqrt(np.diag(cov))
    errs, ses = {}, {}
    for name, predicted, scale in [
        ("mean", mm.mean, u_std),
        ("cov", mm.cov, np.outer(u_std, u_std)),
        ("cross", np.asarray(cov) @ mm.input_output, np.outer(x_std, u_std)),
    ]:
        est, se = stats[name]
        errs[name] = np.abs(est - np.asarray(predicted)) / scale
        ses[name] = se / scale
    return errs, ses


POLICY_CHAIN_CASES = [
    ("rbf", 50, 2, (1,), 1, 12),
    ("rbf", 51, 4, (3,), 1, 10),
    ("rbf", 52, 3, (0, 2), 2, 15),
    ("linear", 62, 2, (1,), 1, 0),
    ("linear", 63, 4, (3,), 2, 0),
]
CHAIN_SPREADS = (0.2, 0.05)


@pytest.mark.parametrize("kind,seed,D,angles,F,N", POLICY_CHAIN_CASES)
def test_policy_moments_full_chain_close_to_monte_carlo(kind, seed, D, angles, F, N):
    """policy.moments(params, m, S) vs sampling states and evaluating policy(params, x).

    Not exact: the features [x, sin, cos] of a Gaussian state are not
    Gaussian, yet the RBF network (or linear map) is moment-matched as if
    they were, the pre-squash is again replaced by a Gaussian before the
    squash, and Cov[x, u] uses PILCO's chained coefficient
    (Cov[x, f] S_f^-1 Cov[f, z] ...), exact only for linear stages. What is
    neglected are the higher cumulants of the features, which vanish
    faster than the spread: relative to the output's standard deviation
    the error of such moment matching is O(s) to O(s^2) for an input
    spread s (one verifies e.g. 10% -> 2% for the variance of case
    rbf-50 when s goes 0.2 -> 0.05; it is not small for wide inputs or
    near the squash's saturation). A wrong formula, by contrast, gives an
    O(1) relative error that does not vanish with s. So, with the same
    standard-normal draws scaled to two spreads s = 0.2 and 0.05 (state
    std ~0.1-0.2 and ~0.03-0.05 rad):

    * at s = 0.05 every entry is within 10% of the relevant standard
      deviations (std u; sqrt(C_aa C_bb); sqrt(S_ii C_bb)) plus 5 SE;
    * going from s = 0.2 to s = 0.05 the worst relative error at least
      halves (up to 5 SE of the MC estimate).
    """
    if kind == "rbf":
        rng, policy, params = _rbf_policy_case(seed, D, angles, F, N)
    else:
        rng = np.random.default_rng(seed)
        policy = LinearPolicy(D, F, u_max=3.0, angle_indices=angles)
        P = policy.feature_dim
        params = LinearParams(
            jnp.asarray(0.5 * rng.standard_normal((F, P))),
            jnp.asarray(0.2 * rng.standard_normal(F)),
        )
    mean = 0.5 * rng.standard_normal(D)
    base = random_cov(rng, np.ones(D), spread=1.0)
    eps = sample_gaussian(rng, np.zeros(D), base)
    control = jax.jit(jax.vmap(policy, in_axes=(None, 0)))
    worst = []
    for s in CHAIN_SPREADS:
        cov = s**2 * base
        mm = policy.moments(params, jnp.asarray(mean), jnp.asarray(cov))
        x = mean + s * eps
        errs, ses = _relative_errors(mm, cov, mc_moments(x, np.asarray(control(params, x))))
        worst.append(max(float(e.max()) for e in errs.values()))
        noise = max(float(v.max()) for v in ses.values())
    for name in errs:
        assert np.all(errs[name] <= 0.1 + N_SE * ses[name]), (name, errs[name], s)
    assert worst[1] <= 0.5 * worst[0] + N_SE * noise, (worst, noise)


# ----------------------------------------------------------------------------- cost


def _tip_cost(D: int, angle: int, cart: int | None, length: float, width: float):
    """Pendulum / cart-pole tip: (x_cart + l sin th, -l cos th), target upright (0, l)."""
    T = np.zeros((2, D + 2))
    T[0, D] = length  # sin(angle)
    T[1, D + 1] = -length  # cos(angle)
    if cart is not None:
        T[0, cart] = 1.0
    return SaturatingCost(jnp.asarray(T), jnp.asarray([0.0, length]), jnp.asarray(width))


def _numpy_cost(c: SaturatingCost, z: np.ndarray) -> np.ndarray:
    d = z @ np.asarray(c.tip_matrix).T - np.asarray(c.target)
    return 1.0 - np.exp(-0.5 * (d * d).sum(1) / float(c.width) ** 2)


@pytest.mark.parametrize("seed,dim_z", [(70, 4), (71, 6)])
def test_expected_cost_augmented_matches_monte_carlo(seed, dim_z):
    """Closed-form E[c] for a Gaussian augmented state z: exact, 5 SE."""
    rng = np.random.default_rng(seed)
    T = rng.standard_normal((2, dim_z))
    c = SaturatingCost(jnp.asarray(T), jnp.asarray(rng.standard_normal(2)), jnp.asarray(0.7))
    mean = 0.5 * rng.standard_normal(dim_z)
    cov = random_cov(rng, np.ones(dim_z), spread=0.4)
    value = expected_cost_augmented(c, jnp.asarray(mean), jnp.asarray(cov))
    z = sample_gaussian(rng, mean, cov)
    cz = _numpy_cost(c, z)
    np.testing.assert_allclose(
        np.asarray(cost(c, jnp.asarray(z[:100]), ())), cz[:100], rtol=1e-12, atol=1e-14
    )
    assert_mc_close("E[c]", cz.mean(), cz.std(ddof=1) / np.sqrt(cz.size), value)


@pytest.mark.parametrize(
    "seed,D,angle,cart,spread",
    [(80, 2, 1, None, 0.3), (81, 4, 3, 0, 0.3), (82, 4, 3, 0, 0.6)],
    ids=["pendulum", "cartpole", "cartpole-wide"],
)
def test_expected_cost_of_gaussian_state_close_to_monte_carlo(seed, D, angle, cart, spread):
    """E[c(x)] for a Gaussian state via the trig augmentation (PILCO's lossSat).

    Approximate: z = [x, sin, cos] is replaced by a Gaussian with its exact
    moments, then the expectation is closed-form for that Gaussian. The
    tip position is a linear map of z, so its mean and covariance are
    exact, but its distribution is not Gaussian; the error is small while
    the angle spread is moderate. Tolerance: 0.02 absolute on a cost in
    [0, 1] (a small fraction of the cost's own spread) plus 5 SE. With no
    angle coordinate z = x is Gaussian and the value is exact (5 SE).
    """
    rng = np.random.default_rng(seed)
    c = _tip_cost(D, angle, cart, length=0.6, width=0.5)
    mean = rng.standard_normal(D)
    mean[angle] = np.pi + 0.3 * rng.standard_normal()
    cov = random_cov(rng, np.ones(D), spread=spread)
    value = expected_cost(c, jnp.asarray(mean), jnp.asarray(cov), (angle,))
    x = sample_gaussian(rng, mean, cov)
    cx = np.asarray(cost(c, jnp.asarray(x), (angle,)))
    a = x[:, [angle]]
    np.testing.assert_allclose(
        cx, _numpy_cost(c, np.concatenate([x, np.sin(a), np.cos(a)], 1)), rtol=1e-12, atol=1e-14
    )
    se = cx.std(ddof=1) / np.sqrt(cx.size)
    assert abs(cx.mean() - float(value)) <= 0.02 + N_SE * se, (cx.mean(), float(value))
    # no angle coordinate: the state is the augmented state and the value is exact
    T = np.asarray(c.tip_matrix)[:, :D]
    c_lin = SaturatingCost(jnp.asarray(T), c.target, c.width)
    exact = expected_cost(c_lin, jnp.asarray(mean), jnp.asarray(cov), ())
    cl = _numpy_cost(c_lin, x)
    assert_mc_close("E[c] (no angles)", cl.mean(), cl.std(ddof=1) / np.sqrt(cl.size), exact)
