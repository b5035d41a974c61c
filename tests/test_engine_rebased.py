"""The difference model re-based on the evaluated policy's own simplified rollout: it is
the difference model on that rollout, and its gradient, which also flows through the
reference, matches central differences."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from gradient_check import assert_matches_central_differences
from test_engine_propagation import GRAD_HORIZON, _gp_seeing_reference, evaluate, make_problem
from test_engine_residual import pendulum_step

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    Gaussian,
    RebasedGPDynamics,
    Reference,
    deterministic_rollout,
    evaluate_policy,
    simplified_model,
)


def _rebased(p, gp, reference_inputs: bool) -> RebasedGPDynamics:
    return RebasedGPDynamics(
        gp, simplified_model(pendulum_step), p.init.mean, GRAD_HORIZON, p.angles, reference_inputs
    )


def _offset_init(p) -> Gaussian:
    """``s_0 = x^R_0 - x^A_0 ~ N(0, Sigma_0)``: the reference starts at the mean."""
    return Gaussian(jnp.zeros_like(p.init.mean), p.init.cov)


def _loop_rollout(p, params) -> Reference:
    """The closed-loop simplified rollout, one Python step at a time (the policy's own call)."""
    x, states, controls = p.init.mean, [p.init.mean], []
    for _ in range(GRAD_HORIZON):
        u = p.policy(params, x)
        x = pendulum_step(x, u)
        states.append(x)
        controls.append(u)
    return Reference(jnp.stack(states), jnp.stack(controls))


def test_the_rollout_is_the_closed_loop_of_the_one_step_model():
    p = make_problem("pendulum")
    states, controls = deterministic_rollout(
        pendulum_step, p.policy, p.params, p.init.mean, GRAD_HORIZON
    )
    looped = _loop_rollout(p, p.params)
    np.testing.assert_allclose(np.asarray(states), np.asarray(looped.states), atol=1e-12)
    np.testing.assert_allclose(np.asarray(controls), np.asarray(looped.controls), atol=1e-12)
    assert np.ptp(np.asarray(states)[:, 1]) > 0.1  # the policy moves the pendulum


def test_rebased_model_is_the_difference_model_on_the_policys_own_rollout():
    """With a GP that also sees the reference state (the input most sensitive to a wrong
    reference): J and the prediction equal the difference model's on the policy's own rollout, for
    two policies; the gradient, through both the propagation and the reference, matches
    central differences. It must differ from the gradient on the same reference held
    fixed, or the check could not tell a reference treated as a constant from one
    differentiated."""
    p = make_problem("pendulum")
    gp, reference_inputs = _gp_seeing_reference(p, None)[0], True
    init, model = _offset_init(p), _rebased(p, gp, reference_inputs)

    def rebased(params):
        return evaluate_policy(p.policy, params, model, p.cost, init)

    def held(params):
        reference = _loop_rollout(p, params)
        return evaluate(p, reference, params, gp=gp, init=init, reference_inputs=reference_inputs)

    for params in (p.params, jax.tree_util.tree_map(lambda a: 1.3 * a, p.params)):
        on_own, on_held = rebased(params), held(params)
        np.testing.assert_allclose(float(on_own.J), float(on_held.J), rtol=1e-10)
        np.testing.assert_allclose(
            np.asarray(on_own.prediction.means), np.asarray(on_held.prediction.means), atol=1e-10
        )
    grad, grad_held = rebased(p.params).grad, held(p.params).grad
    flat = np.concatenate([np.ravel(g) for g in jax.tree_util.tree_leaves(grad)])
    flat_held = np.concatenate([np.ravel(g) for g in jax.tree_util.tree_leaves(grad_held)])
    assert np.abs(flat - flat_held).max() > 1e-3 * np.abs(flat).max()
    assert_matches_central_differences(
        lambda params: rebased(params).J, p.params, grad, n_checks=10, seed=31
    )
