"""The systems written as a user writes one (:mod:`simpilco.systems.examples`), checked
against independent physics: the built-in cart-pole, its energy, and Gymnasium itself."""

from __future__ import annotations

import re

import numpy as np
import pytest

from simpilco.errors import ConfigError
from simpilco.experiments.suite import get_suite
from simpilco.systems import get_system
from simpilco.systems.cartpole import CartPoleParams, energy
from simpilco.systems.examples.cartpole_rig import CartPoleRig

POLE = CartPoleParams(m_cart=0.5, m_pole=0.5, l=0.5, b=0.0, g=9.82, k=0.0)


def _rig(**changes) -> CartPoleRig:
    fields = dict(
        dt=0.1, horizon=20, u_max=10.0, mu_c=0.0, b=0.0, delay=0.0, substeps=20, noise_std=0.0
    )
    return CartPoleRig(**(fields | changes))


def _pushes(seed: int):
    rng = np.random.default_rng(seed)
    return lambda _x: rng.uniform(-10.0, 10.0, 1)


def test_the_rig_without_friction_and_delay_is_the_built_in_cart_pole():
    """The NumPy rig and the built-in frictionless cart-pole (JAX, its own RK4) agree."""
    states, controls = _rig()(_pushes(0), seed=3)
    model = get_system("cartpole", b=0.0, noise_std=0.0, substeps=40)
    for t in range(len(controls)):
        predicted = np.asarray(model.simplified_step(states[t], controls[t]))
        np.testing.assert_allclose(states[t + 1], predicted, atol=1e-6)


def test_the_rig_delays_a_command_by_the_given_time():
    """With the delay a whole period, each period is driven by the previous command."""
    states, controls = _rig(delay=0.1)(_pushes(1), seed=4)
    model = get_system("cartpole", b=0.0, noise_std=0.0, substeps=40)
    previous = np.concatenate([[[0.0]], controls[:-1]])
    for t in range(len(controls)):
        predicted = np.asarray(model.simplified_step(states[t], previous[t]))
        np.testing.assert_allclose(states[t + 1], predicted, atol=1e-6)


def test_coulomb_friction_only_takes_energy_out():
    """No push: without friction the energy is conserved, with it it only falls."""
    idle = lambda _x: np.zeros(1)  # noqa: E731
    free, _ = _rig()(idle, seed=5)
    rubbing, _ = _rig(mu_c=1.0)(idle, seed=5)
    e_free, e_rub = np.asarray(energy(free, POLE)), np.asarray(energy(rubbing, POLE))
    np.testing.assert_allclose(e_free, e_free[0], atol=1e-6)
    assert np.all(np.diff(e_rub) <= 1e-9) and e_rub[-1] < e_rub[0] - 1e-3


def test_the_mountain_car_model_with_the_true_hill_is_gymnasiums_own():
    """``model_step(0.0025)`` repeats Gymnasium's update exactly (float32 apart)."""
    gymnasium = pytest.importorskip("gymnasium")
    env = gymnasium.make("MountainCarContinuous-v0")
    exact = get_system("mountain-car", hill=0.0025)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.uniform(-1.0, 1.0, 1)
        predicted = np.asarray(exact.simplified_step(np.asarray(obs, dtype=float), u))
        for _ in range(5):
            obs, _, terminated, _, _ = env.step(u.astype(np.float32))
        if terminated:
            break
        np.testing.assert_allclose(obs, predicted, atol=1e-5)


def test_a_mountain_car_that_reaches_the_goal_is_a_full_successful_rollout():
    """Pushing along the velocity reaches the goal; the episode ends there and is held."""
    pytest.importorskip("gymnasium")
    system = get_system("mountain-car")
    rollout = system.real_rollout(lambda x: np.array([1.0 if x[1] >= 0 else -1.0]), seed=0)
    assert rollout.states.shape == (system.horizon + 1, 2) and np.isfinite(rollout.states).all()
    assert rollout.states[-1, 0] >= 0.45 and system.is_success(rollout)


@pytest.mark.parametrize(
    ("name", "changes", "message"),
    [
        ("cartpole-rig", {"mu_c": -1.0}, "mu_c (Coulomb friction, N) must be >= 0"),
        ("cartpole-rig", {"delay": 0.003}, "delay (s) must be a whole number of 0.005 s"),
        ("cartpole-rig", {"delay": 0.2}, "from 0 to dt = 0.1"),
        ("mountain-car", {"hill": float("nan")}, "hill (the model's hill coefficient) must be"),
    ],
)
def test_a_bad_example_parameter_names_the_field_and_its_range(name, changes, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        get_system(name, **changes)


def test_the_user_suite_learns_the_example_systems_with_residual():
    suite = get_suite("user")
    assert set(suite.systems) == {"cartpole-rig", "mountain-car"}
    assert suite.learners == ("residual",) and suite.options == {"confirm_rollouts": 0}
    for name in suite.systems:
        assert get_system(name).name  # each loads by its short name
