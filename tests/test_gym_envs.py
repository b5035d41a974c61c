"""The Gymnasium environments of the real systems."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import simpilco.systems  # noqa: F401  (registers the ids)
from simpilco.errors import ConfigError
from simpilco.systems import get_system
from simpilco.systems.gym_envs import CartPoleBandEnv, PendulumSpringEnv
from simpilco.systems.gym_ids import ENV_IDS, register_envs

# check_env recommends a [-1, 1] action box; ours is [-u_max, u_max] on purpose.
ALLOWED = "symmetric and normalized space"


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_env_passes_gymnasiums_checker_without_other_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    others = [str(w.message) for w in caught if ALLOWED not in str(w.message)]
    assert others == []
    env.close()


@pytest.mark.parametrize(
    ("env_id", "name"), [(i, default) for i, (_, default) in sorted(ENV_IDS.items())]
)
def test_env_spaces_and_horizon_follow_the_named_system(env_id, name):
    env = gym.make(env_id).unwrapped
    s = get_system(name)
    assert env.system.config == s.config
    np.testing.assert_array_equal(env.action_space.high, [s.u_max])
    np.testing.assert_array_equal(env.action_space.low, [-s.u_max])
    assert env.observation_space.shape == (s.state_dim,)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    flags = [env.step(rng.uniform(-s.u_max, s.u_max, 1))[2:4] for _ in range(s.horizon)]
    assert [trunc for _, trunc in flags] == [False] * (s.horizon - 1) + [True]
    assert not any(term for term, _ in flags)


def test_env_dynamics_equal_the_real_rollout():
    cfg = get_system("pendulum-spring/k100", noise_std=0.0).config
    env = PendulumSpringEnv(config=cfg)
    x0 = np.array([0.3, 2.5])
    obs, _ = env.reset(seed=1, options={"state": x0})
    controls = np.random.default_rng(0).uniform(-5, 5, size=(40, 1))
    env_states = [obs]
    for u in controls:
        obs, reward, *_ = env.step(u)
        env_states.append(obs)
        assert reward == pytest.approx(-env.system.cost_of(obs[None])[0])
    it = iter(controls)
    ref = env.system.real_rollout(lambda _x: next(it), seed=0, x0=x0)
    np.testing.assert_allclose(np.array(env_states), ref.states, atol=1e-12)


def test_reset_samples_the_initial_distribution_with_np_random():
    env = gym.make("simpilco/CartPoleBand-v0").unwrapped
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.all(np.abs(a) < 1.0)  # near hanging down at rest (std 0.1)


def test_env_accepts_a_system_name_of_its_family_only():
    env = gym.make("simpilco/PendulumSpring-v0", config="pendulum-spring/k500").unwrapped
    assert env.system.config.k == 500.0 and env.system.horizon == 160
    assert env.metadata["render_fps"] == 80
    with pytest.raises(ConfigError, match="PendulumSpringConfig"):
        PendulumSpringEnv(config="cartpole")
    with pytest.raises(ConfigError, match="render_mode"):
        CartPoleBandEnv(render_mode="human")


def test_leaving_the_bounds_terminates_the_episode():
    env = PendulumSpringEnv(config="pendulum")
    env.reset(seed=0, options={"state": [99.9, 0.0]})
    *_, terminated, truncated, _ = env.step(np.array([2.5]))
    assert terminated and not truncated


def test_render_draws_the_state():
    env = gym.make("simpilco/PendulumSpring-v0", render_mode="rgb_array").unwrapped
    env.reset(seed=0, options={"state": [0.0, 0.0]})
    down = env.render()
    env.reset(seed=0, options={"state": [0.0, np.pi]})
    up = env.render()
    assert down.dtype == np.uint8 and down.shape == (400, 400, 3)
    assert np.mean(down != up) > 0.01  # the pendulum moved in the picture
    spring_free = PendulumSpringEnv(config="pendulum", render_mode="rgb_array")
    spring_free.reset(seed=0, options={"state": [0.0, 0.0]})
    assert np.mean(spring_free.render() != down) > 0.001  # the spring is drawn
    cart = CartPoleBandEnv(render_mode="rgb_array")
    cart.reset(seed=0)
    frame = cart.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0


def test_registration_is_idempotent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()
        register_envs()
    assert all(i in gym.registry for i in ENV_IDS)
