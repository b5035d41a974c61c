"""The real system's only door: real_rollout, its record, and the success test."""

import dataclasses
import time

import numpy as np
import pytest
from scipy import stats

from simpilco.errors import ConfigError
from simpilco.systems import CostSpec, Rollout, System, UserSystem, get_system, system_names
from simpilco.systems.integrate import jit_rk4_hold_step


def _zero(_obs):
    return 0.0


@pytest.mark.parametrize("name", system_names())
def test_rollout_shapes_and_times(name):
    s = get_system(name)
    r = s.real_rollout(_zero, seed=0)
    H, D = s.horizon, s.state_dim
    assert r.states.shape == (H + 1, D) and r.controls.shape == (H, 1) and r.times.shape == (H + 1,)
    np.testing.assert_allclose(r.times, s.dt * np.arange(H + 1))
    assert r.horizon == H


def test_same_seed_same_rollout_other_seed_other_rollout():
    s = get_system("cartpole-band/k25")

    def policy(x):
        return 3.0 * np.sin(x[3]) - x[0]

    a, b, c = (s.real_rollout(policy, seed=k) for k in (7, 7, 8))
    for field in ("states", "controls", "times"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.allclose(a.states, c.states)


def test_initial_state_is_drawn_with_the_seeds_generator():
    s = get_system("pendulum-spring/k100", noise_std=0.0, init_std=(0.2, 0.3), init_mean=(0.5, 1))
    r = s.real_rollout(_zero, seed=11)
    z = np.random.default_rng(11).standard_normal(2)
    np.testing.assert_allclose(r.states[0], [0.5 + 0.2 * z[0], 1.0 + 0.3 * z[1]], atol=1e-15)
    given = s.real_rollout(_zero, seed=11, x0=[0.0, 2.0])
    np.testing.assert_array_equal(given.states[0], [0.0, 2.0])


def _user_system():
    return UserSystem(
        name="t", dt=0.1, horizon=5, u_max=1.0, init_mean=(1.0, -1.0, 0.5, 0.0),
        init_std=(0.1, 0.2, 0.3, 0.4), cost=CostSpec(np.eye(4), np.zeros(4), 0.5, ()),
        derivative=lambda x, u: x, rollout=lambda policy, seed: None,
    )  # fmt: skip


@pytest.mark.parametrize(
    "make",
    [
        lambda: get_system("cartpole", init_std=(0.1, 0.2, 0.3, 0.4), init_mean=(1, -1, 0.5, 0)),
        _user_system,
    ],
    ids=["builtin", "user"],
)
def test_initial_state_distribution_moments(make):
    s = make()
    n = 4000
    x = s.sample_initial_states(np.random.default_rng(0), n)
    assert x.shape == (n, 4)
    std = np.sqrt(np.diag(s.init_cov))
    # 5 standard errors: mean err std/sqrt(n); std err about std/sqrt(2n); a
    # correlation's about 1/sqrt(n).
    assert np.all(np.abs(x.mean(0) - s.init_mean) < 5 * std / np.sqrt(n))
    assert np.all(np.abs(x.std(0, ddof=1) - std) < 5 * std / np.sqrt(2 * n))
    corr = np.corrcoef(x.T)[np.triu_indices(4, 1)]
    assert np.all(np.abs(corr) < 5 / np.sqrt(n))
    # One draw is the first row of a batch drawn with the same generator state.
    one = s.sample_initial_state(np.random.default_rng(3))
    np.testing.assert_array_equal(one, s.sample_initial_states(np.random.default_rng(3), 5)[0])


def test_controls_are_clipped_and_held():
    s = get_system("pendulum-spring/k100", noise_std=0.0)
    x0 = np.array([0.0, 0.1])
    big = s.real_rollout(lambda x: 1e3, seed=0, x0=x0)
    exact = s.real_rollout(lambda x: s.u_max, seed=0, x0=x0)
    np.testing.assert_array_equal(big.controls, s.u_max)
    np.testing.assert_array_equal(big.states, exact.states)
    low = s.real_rollout(lambda x: np.array([-7.0]), seed=0, x0=x0)
    np.testing.assert_array_equal(low.controls, -s.u_max)
    inside = s.real_rollout(lambda x: [1.25], seed=0, x0=x0)
    np.testing.assert_array_equal(inside.controls, 1.25)


def test_policy_sees_the_observed_state_once_per_period():
    s = get_system("cartpole-band/k50")
    seen = []

    def policy(x):
        seen.append(np.array(x))
        return 1.0

    r = s.real_rollout(policy, seed=3)
    assert len(seen) == s.horizon
    np.testing.assert_array_equal(np.array(seen), r.states[:-1])


def test_measurement_noise_has_the_configured_std():
    sigma = 0.05
    base = get_system("cartpole-band/k25", duration=20.0)
    noisy = System(base.name, dataclasses.replace(base.config, noise_std=sigma))
    clean = System(base.name, dataclasses.replace(base.config, noise_std=0.0))
    x0 = np.array([0.1, 0.0, 0.5, 0.2])
    # With x0 given, the seed's generator draws only the noise, so the same seed
    # gives the same standard normals; the zero policy makes the true path equal.
    e = (noisy.real_rollout(_zero, 5, x0).states - clean.real_rollout(_zero, 5, x0).states).ravel()
    n = e.size
    assert n > 800
    # n s^2 / sigma^2 ~ chi^2_n for N(0, sigma^2) noise of known mean 0.
    q = n * np.mean(e**2) / sigma**2
    assert stats.chi2.ppf(1e-4, n) < q < stats.chi2.ppf(1 - 1e-4, n)
    assert abs(e.mean()) < 4 * sigma / np.sqrt(n)
    assert stats.kstest(e / sigma, "norm").pvalue > 1e-4


def test_bad_policy_output_is_rejected():
    s = get_system("pendulum")
    with pytest.raises(ConfigError, match="1 control value"):
        s.real_rollout(lambda x: [1.0, 2.0], seed=0)
    with pytest.raises(ConfigError, match="non-finite"):
        s.real_rollout(lambda x: np.nan, seed=0)
    with pytest.raises(ConfigError, match="x0 must have shape"):
        s.real_rollout(_zero, seed=0, x0=[0.0, 0.0, 0.0])


def test_rollout_is_fast_and_does_not_recompile():
    s = get_system("pendulum-spring/k100")
    s.real_rollout(_zero, seed=0)  # warm-up
    size = jit_rk4_hold_step._cache_size()
    start = time.perf_counter()
    s.real_rollout(lambda x: -x[0], seed=1)
    elapsed = time.perf_counter() - start
    assert elapsed < 0.5
    get_system("pendulum-spring/k200", k=321.0).real_rollout(_zero, seed=0)  # new k, dt, u_max
    assert jit_rk4_hold_step._cache_size() == size


def test_rollout_npz_round_trip(tmp_path):
    r = get_system("cartpole").real_rollout(lambda x: x[0], seed=2)
    path = tmp_path / "roll.data"  # written to exactly this path
    r.to_npz(path)
    back = Rollout.from_npz(path)
    for field in ("states", "controls", "times"):
        np.testing.assert_array_equal(getattr(back, field), getattr(r, field))


def test_rollout_validates_shapes_and_is_read_only():
    with pytest.raises(ConfigError, match="H\\+1 states"):
        Rollout(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros(3))
    r = Rollout(np.zeros((3, 2)), np.zeros((2, 1)), np.arange(3.0))
    with pytest.raises(ValueError):
        r.states[0, 0] = 1.0


# ---- success and bounds -----------------------------------------------------------


def _held(system, final_state, seconds):
    """A synthetic rollout resting at hanging-down, then at final_state for `seconds`."""
    H = system.horizon
    times = system.dt * np.arange(H + 1)
    states = np.zeros((H + 1, system.state_dim))
    states[times >= times[-1] - seconds - 1e-12] = final_state
    return Rollout(states, np.zeros((H, 1)), times)


def test_success_needs_the_tip_near_the_target_for_the_whole_last_second():
    s = get_system("pendulum-spring/k100")
    assert s.success_radius == 0.1 and s.success.window == 1.0
    # Tip distance from the target for phi = pi + e is 2 l sin(e/2).
    assert s.is_success(_held(s, [0.0, np.pi + 0.099], 1.0))  # 0.0990 m
    assert s.is_success(_held(s, [0.0, -np.pi - 0.099], 1.0))  # the other way round
    assert not s.is_success(_held(s, [0.0, np.pi + 0.101], 1.0))  # 0.1010 m
    assert not s.is_success(_held(s, [0.0, np.pi], 0.9))  # reached too late
    assert not s.is_success(_held(s, [np.nan, np.pi], 1.0))


def test_cartpole_success_also_needs_the_cart_near_the_middle():
    s = get_system("cartpole-band/k25")
    assert s.success.cart_limit == 0.2
    assert s.is_success(_held(s, [0.0, 0.0, 0.0, np.pi], 1.0))
    # Cart and tip 0.19 m off the middle: tip 0.19 > 0.1 m from the target.
    assert not s.is_success(_held(s, [0.19, 0.0, 0.0, np.pi], 1.0))
    # Tip over the middle (pole leaning back), but the cart 0.21 m away.
    lean = np.pi + np.arcsin(0.21 / 0.5)
    assert not s.is_success(_held(s, [0.21, 0.0, 0.0, lean], 1.0))
    lean = np.pi + np.arcsin(0.19 / 0.5)  # tip on target, cart inside 0.2 m
    tip_drop = 0.5 - 0.5 * np.cos(lean - np.pi)
    assert tip_drop < 0.1 and s.is_success(_held(s, [0.19, 0.0, 0.0, lean], 1.0))


def test_zero_policy_never_succeeds():
    for name in system_names():
        s = get_system(name)
        assert not s.is_success(s.real_rollout(_zero, seed=0))


def test_in_bounds():
    p, c = get_system("pendulum-spring/k500"), get_system("cartpole-band/k120")
    assert p.in_bounds(p.real_rollout(_zero, seed=0).states)
    assert c.in_bounds(c.real_rollout(_zero, seed=0).states)
    assert p.in_bounds([[10.0, 50.0]])  # many turns of the angle are fine
    assert not p.in_bounds([[1e3, 0.0]])
    assert not p.in_bounds([[np.nan, 0.0]])
    assert not c.in_bounds([[51.0, 0.0, 0.0, 0.0]])  # far off any track
    assert not c.in_bounds([[0.0, 0.0, np.inf, 0.0]])


@pytest.mark.parametrize("name", system_names())
def test_random_exploration_stays_in_bounds(name):
    # PILCO's first rollouts apply uniformly random controls; the limits must
    # not flag them.
    s = get_system(name)
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        r = s.real_rollout(lambda _x, rng=rng: rng.uniform(-s.u_max, s.u_max), seed=seed)
        assert s.in_bounds(r.states)
