"""Gymnasium environments as the real system, and the Pendulum-v1 example."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from simpilco.cli import main
from simpilco.errors import ConfigError
from simpilco.systems import get_system
from simpilco.systems.gym_adapter import GymRollout, unwrap_angles

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gym_pendulum.py"


def test_episode_shapes_scaling_clipping_and_repeat():
    env = gymnasium.make("Pendulum-v1")
    steps = []
    real_step = env.step
    env.step = lambda a: (steps.append(np.array(a)), real_step(a))[1]
    run = GymRollout(env, horizon=5, action_scale=0.5, repeat=2)
    states, controls = run(lambda x: np.array([10.0]), seed=0)
    assert states.shape == (6, 3) and controls.shape == (5, 1)
    assert len(steps) == 10  # two environment steps per control period
    assert all(a.dtype == np.float32 and a.shape == (1,) for a in steps)
    np.testing.assert_allclose([a[0] for a in steps], 2.0)  # 0.5 * 10 clipped to the Box
    np.testing.assert_allclose(controls, 4.0)  # the control actually applied: 2.0 / 0.5
    again, _ = run(lambda x: np.array([10.0]), seed=0)
    np.testing.assert_array_equal(states, again)  # seeded reset


def test_unwrap_keeps_angles_continuous():
    prev = np.array([0.0, 3.1])
    nxt = unwrap_angles(np.array([1.0, -3.1]), prev, (1,))
    np.testing.assert_allclose(nxt, [1.0, 2 * np.pi - 3.1])
    np.testing.assert_allclose(unwrap_angles(np.array([1.0, -3.1]), prev, ()), [1.0, -3.1])


def test_errors_and_early_end():
    with pytest.raises(ConfigError, match="must be a gymnasium.spaces.Box"):
        GymRollout(gymnasium.make("CartPole-v1"), horizon=3)
    with pytest.raises(ConfigError, match="horizon must be an integer >= 1"):
        GymRollout("Pendulum-v1", horizon=0)
    with pytest.raises(ConfigError, match="action_scale must be finite and non-zero"):
        GymRollout("Pendulum-v1", horizon=3, action_scale=0.0)
    run = GymRollout("Pendulum-v1", horizon=5)
    with pytest.raises(ConfigError, match="needs reset=.*to start at x0"):
        run(lambda x: np.zeros(1), seed=1, x0=np.zeros(3))
    with pytest.raises(ConfigError, match="on_terminated must be one of absorbing, failure"):
        GymRollout("Pendulum-v1", horizon=3, on_terminated="goal")


def test_a_horizon_past_the_environments_time_limit_is_refused_up_front():
    """It once ran, was cut short by the TimeLimit and counted as a failed rollout."""
    run = GymRollout("Pendulum-v1", horizon=5, repeat=2, make_kwargs={"max_episode_steps": 9})
    with pytest.raises(ConfigError, match=r"horizon x repeat = 5 x 2 = 10 .* 9 steps"):
        run(lambda x: np.zeros(1), seed=1)
    with pytest.raises(ConfigError, match="max_episode_steps"):
        GymRollout(gymnasium.make("Pendulum-v1", max_episode_steps=9), horizon=10)
    GymRollout(gymnasium.make("Pendulum-v1", max_episode_steps=10), horizon=10)


def _climb(state):  # bang-bang on the velocity: reaches MountainCar's goal in about 100 steps
    return np.array([1.0 if state[1] >= 0 else -1.0])


def test_an_episode_that_ends_at_the_goal_holds_its_final_state_when_told_so():
    """MountainCar terminates on reaching the goal; that rollout was padded with NaN and
    counted as failed."""
    run = GymRollout("MountainCarContinuous-v0", horizon=150, on_terminated="absorbing")
    states, controls = run(_climb, seed=0)
    assert states.shape == (151, 2) and controls.shape == (150, 1)
    assert np.all(np.isfinite(states)) and states[-1, 0] >= 0.45
    end = int(np.argmax(states[:, 0] >= 0.45))
    assert 0 < end < 150
    np.testing.assert_array_equal(states[end:], np.repeat(states[end : end + 1], 151 - end, 0))
    np.testing.assert_array_equal(controls[end:], 0.0)


def test_a_termination_not_declared_is_a_failure_with_a_warning_naming_the_option():
    run = GymRollout("MountainCarContinuous-v0", horizon=150)
    with pytest.warns(RuntimeWarning, match="on_terminated"):
        states, controls = run(_climb, seed=0)
    assert len(states) < 151 and len(controls) == len(states) - 1
    states, _ = GymRollout("MountainCarContinuous-v0", horizon=150, on_terminated="failure")(
        _climb, seed=0
    )
    assert len(states) < 151


def test_pendulum_example_system():
    system = get_system(f"{EXAMPLE}:make_system")
    assert (system.state_dim, system.horizon, system.dt, system.u_max) == (2, 50, 0.1, 2.0)
    # bang-bang along the motion: the rod spins, the recorded angle stays continuous
    rollout = system.real_rollout(lambda x: np.array([2.0 if x[0] >= 0 else -2.0]), seed=0)
    phi = rollout.states[:, 1]
    assert np.max(np.abs(np.diff(phi))) < 1.0 and np.max(np.abs(phi)) > 2 * np.pi
    # hanging at rest without torque stays put, as in the simplified model
    still = system.real_rollout(lambda x: np.zeros(1), seed=0, x0=np.zeros(2))
    np.testing.assert_allclose(still.states, 0.0, atol=1e-6)
    # the model is only slightly wrong: one second of a swing from the real initial state
    push = system.real_rollout(lambda x: np.array([1.0]), seed=2)
    model = np.asarray(system.simplified_trajectory(push.states[0], push.controls))
    assert np.max(np.abs(model[:11] - push.states[:11])) < 0.1
    assert np.max(np.abs(model[:11] - push.states[:11])) > 1e-3
    assert system.is_success(
        type(rollout)(np.tile([0.0, np.pi], (51, 1)), np.zeros((50, 1)), 0.1 * np.arange(51))
    )


@pytest.mark.slow
def test_pendulum_example_learns_from_the_cli(tmp_path, capsys):
    """Pendulum-v1 end to end: ``residual`` learns it within 3 real rollouts (seed 0)."""
    out = tmp_path / "run"
    argv = ["learn", "--system", f"{EXAMPLE}:make_system", "--learner", "residual"]
    assert main([*argv, "--seed", "0", "--out", str(out), "--max-rollouts", "3", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["system"] == f"{EXAMPLE}:make_system"
    assert summary["success"] and summary["rollouts_to_success"] <= 3
    assert (out / "figures" / "learning_curve.png").is_file()
    assert main(["export", str(out), "--out", str(tmp_path / "policy.npz")]) == 0
