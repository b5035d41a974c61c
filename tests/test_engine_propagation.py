"""Long-term prediction: exact gradients of J vs finite differences, and
symmetric positive semi-definite covariances along a long horizon, for
plain PILCO (zero reference) and the difference method (nonzero reference)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gradient_check import assert_matches_central_differences

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    Gaussian,
    GPDynamics,
    GPHyperparameters,
    LinearPolicy,
    PolicyEvaluation,
    RBFPolicy,
    Reference,
    SaturatingCost,
    dynamics_features,
    evaluate_policy,
    make_data,
    posterior,
    predict,
    zero_reference,
)
from simpilco.engine.policies import LinearParams, RBFParams


class Problem(NamedTuple):
    policy: object
    params: object
    gp: object
    cost: SaturatingCost
    init: Gaussian
    angles: tuple[int, ...]
    D: int
    F: int


def _toy_dynamics(states: np.ndarray, controls: np.ndarray, system: str) -> np.ndarray:
    """A smooth, pendulum- or cart-pole-like one-step change of the state."""
    dt = 0.1
    if system == "pendulum":  # state (dphi, phi)
        dphi, phi = states.T
        acc = controls[:, 0] - 9.82 * np.sin(phi) - 0.1 * dphi
        return np.stack([dt * acc, dt * dphi + 0.5 * dt**2 * acc], axis=1)
    # cart-pole: state (x, dx, dtheta, theta)
    x, dx, dth, th = states.T
    u = controls[:, 0]
    ddx = (u - 0.5 * dx + 0.2 * dth**2 * np.sin(th)) / (1.0 + 0.3 * np.sin(th) ** 2)
    ddth = -9.82 * np.sin(th) / 0.5 - ddx * np.cos(th) / 0.5
    return dt * np.stack([dx + 0.5 * dt * ddx, ddx, ddth, dth + 0.5 * dt * ddth], axis=1)


def make_problem(system: str, policy_kind: str = "rbf", n: int = 40, seed: int = 0) -> Problem:
    """A well-conditioned problem: the dynamics GP has noise std >= 0.05 (its kernel
    inverse is moderate) and the RBF policy's centres are spread with std ~1 in
    feature space (its own GP, noise 0.01, is then far from singular)."""
    rng = np.random.default_rng(seed)
    if system == "pendulum":
        D, F, angles, u_max, length, width, cart = 2, 1, (1,), 2.5, 1.0, 0.5, None
        start = np.array([0.0, np.pi - 0.6])  # near the top: the cost is not saturated
        lo, hi = np.array([-4.0, -np.pi]), np.array([4.0, np.pi])
    else:
        D, F, angles, u_max, length, width, cart = 4, 1, (3,), 10.0, 0.6, 0.25, 0
        start = np.array([0.1, 0.0, 0.0, np.pi - 0.4])
        lo, hi = np.array([-1.0, -2.0, -4.0, -np.pi]), np.array([1.0, 2.0, 4.0, np.pi])
    states = rng.uniform(lo, hi, (n, D))
    controls = rng.uniform(-u_max, u_max, (n, F))
    targets = _toy_dynamics(states, controls, system) + 0.01 * rng.standard_normal((n, D))
    inputs = np.asarray(dynamics_features(states, controls, angles))
    x_std, y_std = inputs.std(0), targets.std(0)
    hyper = GPHyperparameters(
        jnp.asarray(np.tile(np.log(x_std), (D, 1))),
        jnp.asarray(np.log(y_std)),
        jnp.asarray(np.log(np.maximum(0.05, 0.2 * y_std))),
    )
    gp = posterior(make_data(inputs, targets), hyper)

    if policy_kind == "rbf":
        policy = RBFPolicy(D, F, u_max=u_max, angle_indices=angles, n_centres=8)
        P = policy.feature_dim
        params = RBFParams(
            jnp.asarray(rng.standard_normal((8, P))),
            jnp.asarray(0.5 * rng.standard_normal((8, F))),
            jnp.asarray(np.log(rng.uniform(0.8, 1.5, (F, P)))),
        )
    else:
        policy = LinearPolicy(D, F, u_max=u_max, angle_indices=angles)
        P = policy.feature_dim
        params = LinearParams(
            jnp.asarray(0.5 * rng.standard_normal((F, P))),
            jnp.asarray(0.1 * rng.standard_normal(F)),
        )

    # tip = (x_cart + l sin(theta), -l cos(theta)); target upright (0, l)
    T = np.zeros((2, D + 2))
    T[0, D], T[1, D + 1] = length, -length
    if cart is not None:
        T[0, cart] = 1.0
    cost = SaturatingCost(jnp.asarray(T), jnp.asarray([0.0, length]), jnp.asarray(width))
    init = Gaussian(jnp.asarray(start), jnp.asarray(0.1**2 * np.eye(D)))
    return Problem(policy, params, gp, cost, init, angles, D, F)


def nonzero_reference(problem: Problem, horizon: int, seed: int = 1) -> Reference:
    """A smooth deterministic reference (x^A_t, u^A_t), e.g. a swing-up-like sweep."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, horizon + 1)[:, None]
    amp = rng.uniform(0.3, 1.0, problem.D)
    phase = rng.uniform(0.0, np.pi, problem.D)
    states = amp * np.sin(2.0 * np.pi * t + phase)
    states[:, problem.angles[0]] += np.pi * t[:, 0]  # the angle sweeps to the top
    controls = 0.5 * np.cos(3.0 * np.pi * t[:-1] + rng.uniform(0, np.pi, problem.F))
    return Reference(jnp.asarray(states), jnp.asarray(controls))


def _reference(problem: Problem, kind: str, horizon: int) -> Reference:
    if kind == "zero":
        return zero_reference(horizon, problem.D, problem.F)
    return nonzero_reference(problem, horizon)


def evaluate(
    p: Problem,
    ref: Reference,
    params=None,
    *,
    gp=None,
    init: Gaussian | None = None,
    reference_inputs: bool = False,
    gradient: bool = True,
) -> PolicyEvaluation:
    """:func:`evaluate_policy` of ``p``'s policy on its GP (or ``gp``) in the frame of ``ref``."""
    model = GPDynamics(p.gp if gp is None else gp, ref, p.angles, reference_inputs)
    params = p.params if params is None else params
    init = p.init if init is None else init
    return evaluate_policy(p.policy, params, model, p.cost, init, gradient=gradient)


# ----------------------------------------------------------------------------- gradients

GRAD_HORIZON = 10
GRAD_CASES = [
    ("pendulum", "rbf", "zero"),
    ("pendulum", "rbf", "nonzero"),
    ("cartpole", "rbf", "zero"),
    ("cartpole", "rbf", "nonzero"),
    ("pendulum", "linear", "zero"),
    ("pendulum", "linear", "nonzero"),
]


@pytest.mark.parametrize("system,policy_kind,reference", GRAD_CASES)
def test_gradient_matches_central_differences(system, policy_kind, reference):
    """dJ/dtheta by autodiff vs central differences (float64) on ~10 random coordinates.

    Step h_i = 1e-5 max(1, |theta_i|): the truncation error is
    O(h^2 J''') ~ 1e-10 and the round-off O(eps J / h) ~ 1e-10, so a
    relative tolerance of 1e-5 (absolute floor 1e-8 (1 + max |grad|)) has a
    wide margin yet catches any wrong term in the adjoint.
    """
    p = make_problem(system, policy_kind)
    ref = _reference(p, reference, GRAD_HORIZON)
    J, grad, _ = evaluate(p, ref)
    if policy_kind == "linear":  # (compiling without the gradient for every case costs ~10 s each)
        J_plain = evaluate(p, ref, gradient=False).J
        np.testing.assert_allclose(float(J), float(J_plain), rtol=1e-12)
    assert 0.0 < float(J) < GRAD_HORIZON

    assert_matches_central_differences(
        lambda params: evaluate(p, ref, params).J,
        p.params,
        grad,
        n_checks=10,
        seed=GRAD_CASES.index((system, policy_kind, reference)),
    )


def test_the_gradient_stores_no_kernel_products_per_step():
    """The backward pass through the horizon keeps a few ``n x n`` arrays, not one per
    output pair and step: those would take ``pairs n^2 H 8`` bytes (154 MB here), the
    memory that would otherwise force recomputing every step."""
    n, horizon = 400, 40
    p = make_problem("pendulum", n=n)
    model = GPDynamics(p.gp, zero_reference(horizon, p.D, p.F), p.angles)

    def expected_cost(params):
        return evaluate_policy(p.policy, params, model, p.cost, p.init, gradient=False).J

    memory = jax.jit(jax.grad(expected_cost)).lower(p.params).compile().memory_analysis()
    if memory is None:
        pytest.skip("this backend reports no memory analysis")
    pairs = p.gp.pair_weights.shape[0]
    assert memory.temp_size_in_bytes < pairs * n * n * horizon * 8 / 4


# ----------------------------------------------------------------------------- PSD


@pytest.mark.parametrize("reference", ["zero", "nonzero"])
@pytest.mark.parametrize("system", ["pendulum", "cartpole"])
def test_covariances_symmetric_psd_over_long_horizon(system, reference):
    """H = 100: every predicted state covariance is symmetric and PSD
    (eigenvalues >= -1e-10 times the largest), the control variances are
    nonnegative, and the expected costs lie in [0, 1]."""
    H = 100
    p = make_problem(system)
    ref = _reference(p, reference, H)
    pred = evaluate(p, ref, gradient=False).prediction
    covs = np.asarray(pred.covs)
    assert covs.shape == (H + 1, p.D, p.D)
    assert np.all(np.isfinite(covs)) and np.all(np.isfinite(np.asarray(pred.means)))
    np.testing.assert_allclose(covs, np.swapaxes(covs, 1, 2), rtol=1e-12, atol=0.0)
    eig = np.linalg.eigvalsh(covs)
    scale = np.max(np.abs(eig), axis=1, keepdims=True)
    assert np.all(eig >= -1e-10 * scale), eig.min(1)
    assert np.all(np.asarray(pred.control_vars) >= 0.0)
    costs = np.asarray(pred.costs)
    assert np.all((costs >= 0.0) & (costs <= 1.0))
    # the prediction really spreads out (the test is not about a frozen state)
    assert np.trace(covs[-1]) > 2.0 * np.trace(covs[0])
    np.testing.assert_allclose(np.asarray(pred.means[0]), np.asarray(p.init.mean + ref.states[0]))


# ----------------------------------------------------------------------------- one step vs MC


def _one_step_errors(p: Problem, ref: Reference, spread: float, eps: np.ndarray):
    """Relative errors of one predicted step (state and control moments) vs MC.

    MC truth for s_1 = s_0 + h(q), q = features([s_0, u - u^A]): sample s_0,
    evaluate the policy at x^A_0 + s_0 and the GP's posterior mean and variance
    at q; E[x_1] = mean of s_0 + m(q) (+ x^A_1), Cov[x_1] = sample covariance
    of s_0 + m(q) plus diag of the mean model variance (law of total variance).
    """
    cov0 = spread**2 * np.eye(p.D)
    init = Gaussian(p.init.mean, jnp.asarray(cov0))
    pred = evaluate(p, ref, init=init, gradient=False).prediction
    s0 = np.asarray(p.init.mean) + spread * eps
    x0 = s0 + np.asarray(ref.states[0])
    u = np.asarray(_vmapped_policy(p.policy)(p.params, jnp.asarray(x0)))
    q = dynamics_features(s0, u - np.asarray(ref.controls[0]), p.angles)
    f_mean, f_var = predict(p.gp, q)
    x1 = s0 + np.asarray(f_mean) + np.asarray(ref.states[1])
    N = x1.shape[0]
    out = {}
    for name, samples, model_var, mean, cov in [
        ("state", x1, np.asarray(f_var), pred.means[1], pred.covs[1]),
        ("control", u, np.zeros_like(u), pred.control_means[0], jnp.diag(pred.control_vars[0])),
    ]:
        c = samples - samples.mean(0)
        spread_part = c[:, :, None] * c[:, None, :]
        prod = spread_part + model_var[:, :, None] * np.eye(c.shape[1])[None]
        mc_cov = prod.mean(0)
        # scale: the part of the spread driven by the input (without the model
        # variance, which would otherwise swamp errors in the cross-covariances)
        std = np.sqrt(np.diag(spread_part.mean(0)))
        se_mean = samples.std(0, ddof=1) / np.sqrt(N) / std
        se_cov = prod.std(0, ddof=1) / np.sqrt(N) / np.outer(std, std)
        err_mean = np.abs(samples.mean(0) - np.asarray(mean)) / std
        err_cov = np.abs(mc_cov - np.asarray(cov)) / np.outer(std, std)
        if name == "control":  # only the variances are predicted
            err_cov, se_cov = np.diag(err_cov), np.diag(se_cov)
        out[name] = (max(err_mean.max(), err_cov.max()), max(se_mean.max(), se_cov.max()))
    return out


_POLICY_VMAPS: dict = {}


def _vmapped_policy(policy):
    if policy not in _POLICY_VMAPS:
        _POLICY_VMAPS[policy] = jax.jit(jax.vmap(policy, in_axes=(None, 0)))
    return _POLICY_VMAPS[policy]


@pytest.mark.parametrize("reference", ["zero", "nonzero"])
@pytest.mark.parametrize("system", ["pendulum", "cartpole"])
def test_one_step_close_to_monte_carlo(system, reference):
    """One propagation step (policy -> joint (s, u) -> GP -> s') vs Monte Carlo.

    Approximate for the same reasons as the policy chain (non-Gaussian
    features and controls moment-matched as Gaussians, PILCO's chained
    cross-covariances); the neglected terms vanish with the input spread s
    while a wrong composition (a missing or doubled cross-covariance, a
    reference offset in the wrong place) leaves an O(1) error. With the
    same normal draws at s = 0.2 and s = 0.05 (2e5 samples): at s = 0.05
    every mean and covariance entry is within 10% of the relevant standard
    deviations plus 5 SE, and the worst relative error at least halves
    from s = 0.2 to 0.05 (up to 5 SE).
    """
    p = make_problem(system)
    ref = _reference(p, reference, 1)
    eps = np.random.default_rng(11).standard_normal((200_000, p.D))
    big, small = (_one_step_errors(p, ref, s, eps) for s in (0.2, 0.05))
    for name in ("state", "control"):
        err_big, _ = big[name]
        err_small, se = small[name]
        assert err_small <= 0.1 + 5.0 * se, (name, err_small, se)
        assert err_small <= 0.5 * err_big + 5.0 * se, (name, err_big, err_small, se)


# ----------------------------------------------------------------------------- reference inputs


def _gp_seeing_reference(p: Problem, ref_lengthscale: float | None, seed: int = 5):
    """``p``'s GP data with features of random reference states appended as inputs.

    ``ref_lengthscale`` None: PILCO-style lengthscales (the spread) for the new
    inputs too; a number: that lengthscale for them (huge: the GP ignores them).
    Returns ``(gp_with_reference_inputs, gp_without)`` on the same targets.
    """
    rng = np.random.default_rng(seed)
    inputs = np.asarray(p.gp.inputs)
    n = inputs.shape[0]
    ref_states = rng.uniform(-1.0, 1.0, (n, p.D))
    ref_states[:, p.angles[0]] = rng.uniform(-np.pi, np.pi, n)
    # smooth targets that depend on the reference state too
    targets = np.sin(inputs @ rng.standard_normal((inputs.shape[1], p.D))) + 0.3 * np.cos(
        ref_states[:, :1]
    )
    ref_feats = np.asarray(
        dynamics_features(np.zeros((n, p.D)), np.zeros((n, p.F)), p.angles, ref_states)
    )[:, inputs.shape[1] :]
    aug = np.concatenate([inputs, ref_feats], axis=1)
    spread = np.log(np.maximum(aug.std(0), 1e-3))
    log_l = np.tile(spread, (p.D, 1))
    if ref_lengthscale is not None:
        log_l[:, inputs.shape[1] :] = np.log(ref_lengthscale)
    hyper = GPHyperparameters(
        jnp.asarray(log_l),
        jnp.asarray(np.log(targets.std(0))),
        jnp.asarray(np.log(np.maximum(0.05, 0.2 * targets.std(0)))),
    )
    seeing = posterior(make_data(aug, targets), hyper)
    plain = posterior(
        make_data(inputs, targets),
        hyper._replace(log_lengthscales=jnp.asarray(log_l[:, : inputs.shape[1]])),
    )
    return seeing, plain


def test_reference_inputs_the_gp_ignores_change_nothing():
    """With lengthscale 1e6 on the reference features the kernel does not depend
    on them (to 1e-12), so J with reference inputs must equal J of the GP
    without them: the plumbing (which block, which cross-covariance) is right."""
    p = make_problem("cartpole")
    ref = nonzero_reference(p, GRAD_HORIZON)
    seeing, plain = _gp_seeing_reference(p, ref_lengthscale=1e6)
    J_seeing = evaluate(p, ref, gp=seeing, reference_inputs=True, gradient=False).J
    J_plain = evaluate(p, ref, gp=plain, gradient=False).J
    np.testing.assert_allclose(float(J_seeing), float(J_plain), rtol=1e-9)


def test_reference_inputs_one_step_close_to_monte_carlo():
    """One step with reference inputs the GP uses, against Monte Carlo with the
    GP evaluated at ``[features(q), features(x^A_0)]``: the same tolerance and
    shrinking-spread argument as :func:`test_one_step_close_to_monte_carlo`."""
    p = make_problem("cartpole")
    ref = nonzero_reference(p, 1)
    seeing, _ = _gp_seeing_reference(p, ref_lengthscale=None)
    eps = np.random.default_rng(13).standard_normal((200_000, p.D))
    errors = []
    for spread in (0.2, 0.05):
        init = Gaussian(p.init.mean, jnp.asarray(spread**2 * np.eye(p.D)))
        pred = evaluate(
            p, ref, gp=seeing, init=init, reference_inputs=True, gradient=False
        ).prediction
        s0 = np.asarray(p.init.mean) + spread * eps
        u = np.asarray(_vmapped_policy(p.policy)(p.params, jnp.asarray(s0 + ref.states[0])))
        ref_rows = np.broadcast_to(np.asarray(ref.states[0]), s0.shape)
        q = dynamics_features(s0, u - np.asarray(ref.controls[0]), p.angles, ref_rows)
        f_mean, f_var = predict(seeing, q)
        x1 = s0 + np.asarray(f_mean) + np.asarray(ref.states[1])
        c = x1 - x1.mean(0)
        spread_part = c[:, :, None] * c[:, None, :]
        prod = spread_part + np.asarray(f_var)[:, :, None] * np.eye(p.D)[None]
        std = np.sqrt(np.diag(spread_part.mean(0)))
        scale = np.outer(std, std)
        se = max(
            (x1.std(0, ddof=1) / np.sqrt(len(x1)) / std).max(),
            (prod.std(0, ddof=1) / np.sqrt(len(x1)) / scale).max(),
        )
        err = max(
            (np.abs(x1.mean(0) - np.asarray(pred.means[1])) / std).max(),
            (np.abs(prod.mean(0) - np.asarray(pred.covs[1])) / scale).max(),
        )
        errors.append((err, se))
    (err_big, _), (err_small, se) = errors
    assert err_small <= 0.1 + 5.0 * se, (err_small, se)
    assert err_small <= 0.5 * err_big + 5.0 * se, (err_big, err_small, se)


def test_reference_inputs_gradient_matches_central_differences():
    p = make_problem("cartpole")
    ref = nonzero_reference(p, GRAD_HORIZON)
    seeing, _ = _gp_seeing_reference(p, ref_lengthscale=None)

    def evaluated(params):
        return evaluate(p, ref, params, gp=seeing, reference_inputs=True)

    grad = evaluated(p.params).grad
    assert_matches_central_differences(
        lambda params: evaluated(params).J, p.params, grad, n_checks=10, seed=21
    )
