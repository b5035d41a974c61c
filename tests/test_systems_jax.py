"""The simplified model as JAX: a whole rollout jits, vmaps and differentiates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.systems import get_system


def _rollout_cost(system):
    """J(theta): sum of saturating costs of a lax.scan rollout from init_mean.

    Policy ``u = u_max tanh(w . [x, sin a, cos a] + b)`` with theta = (w, b).
    """
    tip_matrix = jnp.asarray(system.cost.tip_matrix)
    target = jnp.asarray(system.cost.target)
    width = system.cost.width
    angles = jnp.array(system.angle_indices)

    def augment(x):
        return jnp.concatenate([x, jnp.sin(x[angles]), jnp.cos(x[angles])])

    def cost(theta):
        def step(x, _):
            z = augment(x)
            u = system.u_max * jnp.tanh(theta[:-1] @ z + theta[-1])
            nxt = system.simplified_step(x, u)
            d = tip_matrix @ augment(nxt) - target
            return nxt, 1.0 - jnp.exp(-(d @ d) / (2 * width**2))

        _, costs = jax.lax.scan(step, jnp.asarray(system.init_mean), None, length=system.horizon)
        return jnp.sum(costs)

    return cost


@pytest.mark.parametrize("name", ["pendulum-spring/k100", "cartpole-band/k25"])
def test_rollout_jits_vmaps_and_matches_the_plain_loop(name):
    s = get_system(name)
    cost = _rollout_cost(s)
    n_theta = s.state_dim + 2 * len(s.angle_indices) + 1
    thetas = jnp.asarray(np.random.default_rng(0).normal(size=(6, n_theta)))
    batch = jax.jit(jax.vmap(cost))(thetas)
    assert batch.shape == (6,)
    singles = jnp.array([jax.jit(cost)(t) for t in thetas])
    np.testing.assert_allclose(batch, singles, rtol=1e-12)
    # Without scan: the same numbers from a Python loop over single steps.
    step = jax.jit(s.simplified_step)
    th = np.asarray(thetas[0])
    x, total = np.asarray(s.init_mean), 0.0
    for _ in range(s.horizon):
        a = x[list(s.angle_indices)]
        z = np.concatenate([x, np.sin(a), np.cos(a)])
        x = np.asarray(step(x, s.u_max * np.tanh(th[:-1] @ z + th[-1])))
        total += float(s.cost_of(x[None])[0])
    assert float(batch[0]) == pytest.approx(total, rel=1e-10)


@pytest.mark.parametrize("name", ["pendulum-spring/k200", "cartpole-band/k50"])
def test_gradient_matches_central_finite_differences(name):
    s = get_system(name)
    cost = _rollout_cost(s)
    n_theta = s.state_dim + 2 * len(s.angle_indices) + 1
    theta = jnp.asarray(np.random.default_rng(1).normal(size=n_theta) * 0.3)
    grad = np.asarray(jax.jit(jax.grad(cost))(theta))
    f = jax.jit(cost)
    h = 1e-6
    fd = np.array(
        [(f(theta.at[i].add(h)) - f(theta.at[i].add(-h))) / (2 * h) for i in range(n_theta)]
    )
    assert np.max(np.abs(grad)) > 1e-3  # the check is not vacuous
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))


def test_simplified_step_clips_and_accepts_scalar_or_vector_controls():
    s = get_system("pendulum")
    x = jnp.array([0.1, 0.2])
    step = jax.jit(s.simplified_step)
    np.testing.assert_array_equal(step(x, 100.0), step(x, s.u_max))
    np.testing.assert_array_equal(step(x, jnp.array([1.0])), step(x, 1.0))
    # Clipping blocks the gradient with respect to a saturated control.
    g = jax.jit(jax.grad(lambda u: s.simplified_step(x, u)[0]))
    assert float(g(100.0)) == 0.0 and float(g(1.0)) != 0.0


def test_simplified_step_vmaps_over_states_and_controls():
    s = get_system("cartpole-band/k120")
    xs = jnp.asarray(np.random.default_rng(2).normal(size=(5, 4)))
    us = jnp.linspace(-3.0, 3.0, 5)
    batch = jax.vmap(s.simplified_step)(xs, us)
    np.testing.assert_allclose(
        batch,
        jnp.stack([jax.jit(s.simplified_step)(x, u) for x, u in zip(xs, us, strict=True)]),
        rtol=1e-13,
    )
