"""The one entry point ``evaluate_policy``: what it returns, and that it compiles one
program per policy, model type, static parts of the model and gradient flag while
new arrays (a refitted GP, a simplified model's traced parameters) reuse it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from test_engine_propagation import make_problem
from test_engine_residual import pendulum_step

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import GPDynamics, ResidualDynamics, evaluate_policy, zero_reference


def test_one_program_per_model_kind_static_parts_and_gradient_flag():
    p = make_problem("pendulum", "linear")

    def scaled_pendulum(gain, x, u):
        return pendulum_step(x, gain * u)

    def residual(gain: float, horizon: int = 3) -> ResidualDynamics:
        model = jax.tree_util.Partial(scaled_pendulum, jnp.array(gain))
        return ResidualDynamics(model, None, horizon, p.angles)

    def run(model, gradient):
        return evaluate_policy(p.policy, p.params, model, p.cost, p.init, gradient=gradient)

    compiled = evaluate_policy._cache_size()

    def new_programs() -> int:
        nonlocal compiled
        before, compiled = compiled, evaluate_policy._cache_size()
        return compiled - before

    tree = jax.tree_util.tree_structure
    assert tree(residual(1.0)) == tree(residual(0.5)) != tree(residual(0.5, horizon=4))
    first = run(residual(1.0), gradient=False)
    assert new_programs() == 1 and first.grad is None
    second = run(residual(0.5), gradient=False)
    assert new_programs() == 0
    assert not np.allclose(np.asarray(first.prediction.means), np.asarray(second.prediction.means))
    with_grad = run(residual(0.5), gradient=True)
    assert new_programs() == 1
    assert tree(with_grad.grad) == tree(p.params)
    np.testing.assert_allclose(float(with_grad.J), float(second.J), rtol=1e-12)
    run(residual(0.5, horizon=4), gradient=False)
    assert new_programs() == 1

    ref = zero_reference(3, p.D, p.F)
    refitted = jax.tree_util.tree_map(lambda leaf: 1.01 * leaf, p.gp)
    on_gp = run(GPDynamics(p.gp, ref, p.angles), gradient=False)
    assert new_programs() == 1
    on_refitted = run(GPDynamics(refitted, ref, p.angles), gradient=False)
    assert new_programs() == 0
    assert float(on_gp.J) != float(on_refitted.J)
    assert float(on_gp.J) == float(on_gp.prediction.costs[1:].sum())
