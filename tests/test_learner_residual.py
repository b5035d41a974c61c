"""The ``residual`` learner: its training data, the loop end to end on a tiny
budget, and (slow) the case where the simplified model is exact."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.engine import dynamics_features
from simpilco.engine.gp import fit_gp
from simpilco.learners import learn
from simpilco.learners.residual import ResidualFrame, with_gp_mean
from simpilco.systems import get_system


def _known_residual(x, u):
    return np.array([0.05 * np.sin(x[1]) + 0.01 * u[0], -0.02 * x[0]])


def test_training_targets_are_the_simplified_models_one_step_errors():
    """On transitions built as ``x' = f(x, u) + r(x, u)`` the targets are exactly
    ``r`` and the inputs are ``dynamics_features(x, u)``; on a real rollout of the
    pendulum (whose simplified model is exact) they are only noise-sized."""
    system = get_system("pendulum-spring/k100")
    frame = ResidualFrame.for_system(system)
    step = jax.jit(system.simplified_step)
    rng = np.random.default_rng(0)
    trajectories, expected = [], []
    for _ in range(2):
        x = rng.normal([0.0, 1.0], 1.0)
        states, controls = [x], rng.uniform(-5.0, 5.0, (7, 1))
        for u in controls:
            r = _known_residual(states[-1], u)
            expected.append(r)
            states.append(np.asarray(step(jnp.asarray(states[-1]), u)) + r)
        trajectories.append((np.array(states), controls))
    inputs, targets = frame.training_data(trajectories, system.angle_indices)
    np.testing.assert_allclose(targets, np.array(expected), rtol=0.0, atol=1e-12)
    features = [dynamics_features(s[:-1], c, system.angle_indices) for s, c in trajectories]
    np.testing.assert_allclose(inputs, np.concatenate(features), rtol=0.0, atol=0.0)

    exact = get_system("pendulum")
    rollout = exact.real_rollout(lambda _x: rng.uniform(-2.5, 2.5, 1), seed=1)
    _, noise_only = ResidualFrame.for_system(exact).training_data(
        [(rollout.states, rollout.controls)], exact.angle_indices
    )
    # x'_obs - f(x_obs) = n' + f(x) - f(x + n) ~ n' - A n: a few noise std (0.01)
    assert noise_only.shape == (exact.horizon, 2)
    assert np.abs(noise_only).max() < 10.0 * exact.config.noise_std


@pytest.mark.slow
def test_exact_simplified_model_first_rollout_succeeds_and_gp_learns_zero(tmp_path):
    """``pendulum`` (k = 0): the simplified model is the real one up to measurement
    noise (std 0.01). The CMA-ES policy succeeds on the first real rollout, and
    the residual GP trained on it (one confirming iteration) has a signal
    standard deviation below 0.05 on both outputs: g ~ 0. (~3 min.)"""
    result = learn(
        "pendulum", "residual", 0, tmp_path / "run", max_rollouts=2, confirm_rollouts=1,
        plots=False, quiet=True,
    )  # fmt: skip
    assert result.rollouts_to_success == 1
    lines = [json.loads(s) for s in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert lines[0]["success"] and lines[1]["kind"] == "policy"
    assert max(lines[1]["gp"]["signal_std"]) < 0.05, lines[1]["gp"]


def test_gp_mean_model_adds_the_learned_residual_to_the_simplified_step():
    """On transitions ``x' = f(x, u) + r(x, u)`` with a smooth known ``r``, the
    deterministic model ``f + m_g`` predicts held-out transitions to within a small
    fraction of ``r``, inside a jitted call (the GP is traced data); with
    the GP trained on zero residuals it is ``f``."""
    system = get_system("pendulum-spring/k100")
    frame = ResidualFrame.for_system(system)
    step = jax.jit(system.simplified_step)
    rng = np.random.default_rng(2)
    x = rng.uniform([-3.0, -np.pi], [3.0, np.pi], (260, 2))
    u = rng.uniform(-5.0, 5.0, (260, 1))
    r = np.array([_known_residual(xi, ui) for xi, ui in zip(x, u, strict=True)])
    nxt = np.asarray(jax.vmap(step)(jnp.asarray(x), jnp.asarray(u))) + r
    trajectories = [(np.stack([x[i], nxt[i]]), u[i : i + 1]) for i in range(200)]
    inputs, targets = frame.training_data(trajectories, system.angle_indices)
    gp = fit_gp(inputs, targets, restarts=0, max_iter=200).posterior
    model = with_gp_mean(system.simplified_step, gp, system.angle_indices)
    predicted = jax.jit(jax.vmap(lambda m, a, b: m(a, b), in_axes=(None, 0, 0)))(
        model, jnp.asarray(x[200:]), jnp.asarray(u[200:])
    )
    error = np.abs(np.asarray(predicted) - nxt[200:])
    assert np.all(error.max(0) < 0.1 * np.abs(r[200:]).max(0))

    zero = fit_gp(inputs, 0.0 * targets, restarts=0, max_iter=20).posterior
    flat = with_gp_mean(system.simplified_step, zero, system.angle_indices)
    np.testing.assert_allclose(
        flat(jnp.asarray(x[0]), jnp.asarray(u[0])), step(x[0], u[0]), rtol=0, atol=1e-8
    )
