"""Systems answer the declared interfaces, and their physical parameters are JAX pytrees."""

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gradient_check import assert_matches_central_differences

from simpilco.systems import (
    CostSpec,
    LearningSystem,
    RealSystem,
    SimplifiedModel,
    Task,
    UserSystem,
    get_system,
    system_names,
)
from simpilco.systems.cartpole import CartPoleParams
from simpilco.systems.integrate import rk4_hold_step
from simpilco.systems.pendulum import PendulumParams

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gym_pendulum.py"


def _user_system(**changes):
    fields = dict(
        name="t",
        dt=0.1,
        horizon=5,
        u_max=1.0,
        init_mean=(0.0, 0.0),
        cost=CostSpec(np.eye(2), np.zeros(2), 0.5, ()),
        derivative=lambda x, u: jnp.stack([x[1], u[0] - x[0]]),
        rollout=lambda policy, seed: (np.zeros((6, 2)), np.zeros((5, 1))),
    )
    fields.update(changes)
    return UserSystem(**fields)


def _systems():
    yield from ((name, get_system(name)) for name in system_names())
    yield "user-derivative", _user_system()
    yield "user-step", _user_system(derivative=None, step=lambda x, u: x + 0.1 * u[0])
    yield "gym-pendulum-v1", get_system(f"{EXAMPLE}:make_system")


@pytest.mark.parametrize(("label", "system"), list(_systems()), ids=lambda v: str(v)[:30])
def test_every_system_answers_the_protocols(label, system):
    assert isinstance(system, LearningSystem), label
    assert isinstance(system.real, RealSystem)
    assert isinstance(system.model, SimplifiedModel)
    assert isinstance(system.task, Task)
    # every member is there without a probe: goal_state may be None, model_error empty
    assert system.goal_state is None or system.goal_state.shape == (system.state_dim,)
    assert isinstance(system.model_error, tuple)
    assert dataclasses.is_dataclass(system.config)
    # the interface is the parts': the system's step is its model's step
    x, u = np.asarray(system.init_mean), np.full(system.control_dim, 0.3)
    np.testing.assert_array_equal(system.simplified_step(x, u), system.model.step(x, u))


def test_goal_state_is_known_for_the_thesis_systems_and_not_for_a_plain_user_system():
    np.testing.assert_array_equal(get_system("cartpole").goal_state, [0.0, 0.0, 0.0, np.pi])
    assert _user_system().goal_state is None
    np.testing.assert_array_equal(get_system(f"{EXAMPLE}:make_system").goal_state, [0.0, np.pi])


def test_an_object_missing_a_member_does_not_answer_the_protocol():
    class NoRollout:
        def step(self, x, u):
            return x

    assert not isinstance(NoRollout(), RealSystem)
    assert not isinstance(NoRollout(), SimplifiedModel)  # no step_forced
    assert not isinstance(get_system("pendulum").task, LearningSystem)


def test_system_equality_and_hash_ignore_the_derived_parts():
    a, b = get_system("pendulum-spring/k100"), get_system("pendulum-spring/k100")
    assert a == b and hash(a) == hash(b) and a.task is not b.task
    assert a != get_system("pendulum-spring/k100", k=101.0)


# ---- physical parameters as pytrees -------------------------------------------------------

CASES = [
    ("pendulum-spring/k100", np.array([0.5, np.pi - 0.2]), PendulumParams),  # in contact
    ("cartpole-band/k50", np.array([0.3, 0.1, 0.5, 2.0]), CartPoleParams),
]


@pytest.mark.parametrize(("name", "x", "kind"), CASES, ids=[c[0] for c in CASES])
def test_gradient_of_one_step_wrt_the_parameters_matches_finite_differences(name, x, kind):
    s = get_system(name)
    params = s.physics.params(s.config)
    assert isinstance(params, kind)
    assert len(jax.tree_util.tree_leaves(params)) == len(dataclasses.fields(kind))

    @jax.jit
    def value(p):
        nxt = rk4_hold_step(s.physics.derivative, x, jnp.array([0.7]), p, s.dt, s.u_max, 10)
        return jnp.sum(jnp.sin(nxt))

    grad = jax.jit(jax.grad(value))(params)
    assert isinstance(grad, kind)  # the gradient is a parameter record too
    assert float(grad.k) != 0.0  # the spring (in contact) or the band acts
    assert_matches_central_differences(value, params, grad, n_checks=len(grad.__dict__), seed=0)


def test_traced_parameters_give_the_numbers_of_constant_ones():
    s = get_system("pendulum-spring/k200")
    params = s.physics.params(s.config)
    x, u = jnp.array([1.0, 2.9]), jnp.array([0.4])

    def step(p):
        return rk4_hold_step(s.physics.derivative, x, u, p, s.dt, s.u_max, 10)

    np.testing.assert_allclose(jax.jit(step)(params), step(params), rtol=1e-14, atol=1e-14)
    stiffer = dataclasses.replace(params, k=2.0 * params.k)
    assert not np.allclose(jax.jit(step)(stiffer), step(params))
