"""The difference learner's CMA-ES initial policy on the simplified model."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.engine import (
    Gaussian,
    RBFPolicy,
    ResidualDynamics,
    SaturatingCost,
    evaluate_policy,
    simplified_model,
)
from simpilco.learners.anchored_search import anchored_cma, search_draws
from simpilco.learners.initial_policy import (
    plain_cma,
    rollouts_succeed,
    sampled_costs,
    simplified_rollout,
)
from simpilco.learners.refinement import refine_by_continuation, refine_under_propagation
from simpilco.systems import get_system
from simpilco.systems.rollout import Rollout


@pytest.fixture(scope="module")
def anchored():
    system = get_system("cartpole")
    policy = RBFPolicy.for_system(system, 20)
    # A budget far too small to learn a swing-up: whatever balances comes from the anchoring.
    found = anchored_cma(system, policy, seed=3, sigma=1.0, popsize=8, generations=4, runs=2)
    return system, policy, found


def _unravel(system, policy, theta):
    _, unravel = jax.flatten_util.ravel_pytree(
        policy.init_params(0, system.init_mean, system.init_cov)
    )
    return unravel(jnp.asarray(theta))


def _assert_balances(system, policy, theta):
    """Simplified-model rollouts from 8 states near the goal keep the tip at the target."""
    params = _unravel(system, policy, theta)
    rng = np.random.default_rng(0)
    starts = system.goal_state + 0.05 * rng.standard_normal((8, system.state_dim))
    rollout = jax.jit(jax.vmap(lambda x0: simplified_rollout(system, policy, params, x0)[0]))
    states = np.asarray(rollout(jnp.asarray(starts)))
    tip_error = np.linalg.norm(
        system.tip(states.reshape(-1, system.state_dim)) - system.cost.target, axis=-1
    )
    assert tip_error.max() < 0.1, "the goal LQR half of the policy must hold the pole up"
    assert np.abs(states[:, :, 0]).max() < 0.5


def test_anchored_policy_balances_from_near_the_goal(anchored):
    system, policy, found = anchored
    _assert_balances(system, policy, found.theta)


def test_the_anchored_search_keeps_the_runs_it_did_not_choose(anchored):
    """The chosen run is the first by the search's rule (swings up from the mean, then from
    most held-out starts, then the lowest cost over its starts); the other run is kept."""
    system, policy, found = anchored
    (other,) = found.others
    assert not np.array_equal(other, found.theta)
    draws = search_draws(system, 3)
    model = simplified_model(system.simplified_step)

    def rank(flat):
        ok = rollouts_succeed(model, system, policy, flat, draws.checks)
        return (
            not ok[0],
            -float(np.mean(ok[1:])),
            sampled_costs(model, system, policy, flat, draws.starts)[0],
        )

    assert rank(found.theta) <= rank(other)


def test_anchored_policy_is_near_zero_at_the_goal(anchored):
    system, policy, found = anchored
    _, unravel = jax.flatten_util.ravel_pytree(
        policy.init_params(0, system.init_mean, system.init_cov)
    )
    u = policy(unravel(jnp.asarray(found.theta)), jnp.asarray(system.goal_state))
    assert abs(float(u[0])) < 0.05 * system.u_max


def test_search_reports_its_effort_and_reference(anchored):
    system, _, found = anchored
    assert found.generations == 4 and found.runs == 2
    assert found.states.shape == (system.horizon + 1, system.state_dim)
    assert found.controls.shape == (system.horizon, system.control_dim)
    np.testing.assert_allclose(found.states[0], system.init_mean)
    assert np.all(np.abs(found.controls) <= system.u_max)


def test_plain_search_is_deterministic_and_lowers_the_cost():
    system = get_system("pendulum")
    policy = RBFPolicy.for_system(system, 5)
    start = policy.init_params(0, system.init_mean, system.init_cov)
    runs = [
        plain_cma(system, policy, start, seed=1, sigma=0.5, popsize=8, generations=6)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].theta, runs[1].theta)
    x0 = jnp.asarray(system.init_mean)
    start_states, _ = simplified_rollout(system, policy, start, x0)
    start_cost = float(np.sum(system.cost_of(np.asarray(start_states))[1:]))
    assert runs[0].cost <= start_cost + 1e-9


def test_refinement_lowers_the_propagated_cost_and_keeps_its_reference():
    """L-BFGS on J_f (the simplified model under linearised Gaussian propagation):
    J_f falls, the reported J_f is J_f of the returned theta (recomputed), and
    the reference is the returned theta's deterministic simplified rollout."""
    system = get_system("pendulum", duration=1.5)
    policy = RBFPolicy.for_system(system, 5)
    start = policy.init_params(0, system.init_mean, system.init_cov)
    found = plain_cma(system, policy, start, seed=1, sigma=0.5, popsize=8, generations=3)
    refined = refine_under_propagation(system, policy, found, iterations=15)
    assert refined.J_after < refined.J_before
    assert 0 < refined.iterations <= 15
    _, unravel = jax.flatten_util.ravel_pytree(start)
    params = unravel(jnp.asarray(refined.policy.theta))
    init = Gaussian(jnp.asarray(system.init_mean), jnp.asarray(system.init_cov))
    model = ResidualDynamics(
        system.simplified_step, None, system.horizon, tuple(system.angle_indices)
    )
    sat = SaturatingCost.from_spec(system.cost)
    J = evaluate_policy(policy, params, model, sat, init, gradient=False).J
    np.testing.assert_allclose(float(J), refined.J_after, rtol=1e-10)
    states, controls = simplified_rollout(system, policy, params, jnp.asarray(system.init_mean))
    np.testing.assert_allclose(refined.policy.states, np.asarray(states), rtol=1e-12)
    np.testing.assert_allclose(refined.policy.controls, np.asarray(controls), rtol=1e-12)
    assert refined.policy.cost == pytest.approx(float(system.cost_of(np.asarray(states))[1:].sum()))
    assert refined.policy.seconds >= found.seconds + refined.seconds - 1e-6


def test_sampled_costs_average_rollouts_written_out_step_by_step():
    """The batched estimate against a plain Python loop of policy and model, with the
    system's cost and with a cost that also pays for the angular velocity."""
    system = get_system("pendulum", duration=1.0)
    policy = RBFPolicy.for_system(system, 4)
    inits = [policy.init_params(k, system.init_mean, system.init_cov) for k in range(3)]
    flats = [np.asarray(jax.flatten_util.ravel_pytree(p)[0]) for p in inits]
    _, unravel = jax.flatten_util.ravel_pytree(inits[0])
    starts = np.random.default_rng(0).normal(system.init_mean, 0.3, (5, system.state_dim))
    model = simplified_model(system.simplified_step)
    got = sampled_costs(model, system, policy, flats, starts)
    # ``cost`` replaced by one that also pays for the angular velocity x[0]: a third row of the
    # tip matrix, ``0.3 dtheta`` against 0.
    spec = system.cost
    speed = dataclasses.replace(
        spec,
        tip_matrix=np.vstack([spec.tip_matrix, 0.3 * np.eye(1, spec.tip_matrix.shape[1])]),
        target=np.append(spec.target, 0.0),
    )
    got_speed = sampled_costs(model, system, policy, flats, starts, cost=speed)
    step = jax.jit(lambda params, x: system.simplified_step(x, policy(params, x)))  # one step
    expected, expected_speed = [], []
    for flat in flats:
        params, total, total_speed = unravel(jnp.asarray(flat)), 0.0, 0.0
        for x0 in starts:
            x, states = jnp.asarray(x0), []
            for _ in range(system.horizon):
                x = step(params, x)
                states.append(np.asarray(x))
            states = np.array(states)
            total += float(system.cost_of(states).sum())
            d2 = np.sum((spec.tip(states) - spec.target) ** 2, -1) + (0.3 * states[:, 0]) ** 2
            total_speed += float(np.sum(1.0 - np.exp(-d2 / (2 * spec.width**2))))
        expected.append(total / len(starts))
        expected_speed.append(total_speed / len(starts))
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    np.testing.assert_allclose(got_speed, expected_speed, rtol=1e-9)
    assert np.all(got_speed > got)


def test_rollouts_succeed_judges_each_start_as_its_own_rollout_would(anchored):
    """The batched verdicts against :func:`simplified_rollout` and ``is_success`` start by start."""
    system, policy, found = anchored
    rng = np.random.default_rng(4)
    starts = np.vstack([system.goal_state, system.sample_initial_states(rng, 5)])
    model = simplified_model(system.simplified_step)
    got = rollouts_succeed(model, system, policy, found.theta, starts)
    params, times = _unravel(system, policy, found.theta), system.dt * np.arange(system.horizon + 1)
    expected = []
    for x0 in starts:
        states, controls = simplified_rollout(system, policy, params, jnp.asarray(x0))
        expected.append(system.is_success(Rollout(np.asarray(states), np.asarray(controls), times)))
    assert got == expected
    assert got[0]  # balanced from the goal by the anchoring


def test_continuation_stages_never_raise_their_own_propagated_cost():
    """Each stage keeps its start unless L-BFGS lowered J_f under its own ``s S_0``;
    the last stage (``s = 1``) is then no worse than its start under ``S_0``."""
    system = get_system("pendulum", duration=1.5)
    policy = RBFPolicy.for_system(system, 5)
    start = policy.init_params(0, system.init_mean, system.init_cov)
    theta = np.asarray(jax.flatten_util.ravel_pytree(start)[0])
    scales = (0.01, 0.3, 1.0)
    stages = refine_by_continuation(system, policy, theta, iterations=8, scales=scales)
    assert len(stages) == len(scales)
    _, unravel = jax.flatten_util.ravel_pytree(start)
    sat, angles = SaturatingCost.from_spec(system.cost), tuple(system.angle_indices)

    def propagated(flat, scale):
        init = Gaussian(jnp.asarray(system.init_mean), scale * jnp.asarray(system.init_cov))
        params = unravel(jnp.asarray(flat))
        model = ResidualDynamics(system.simplified_step, None, system.horizon, angles)
        return float(evaluate_policy(policy, params, model, sat, init, gradient=False).J)

    previous = theta
    for stage, scale in zip(stages, scales, strict=True):
        assert propagated(stage, scale) <= propagated(previous, scale) + 1e-9
        previous = stage
    assert propagated(stages[0], scales[0]) < propagated(theta, scales[0])  # the first stage moved
