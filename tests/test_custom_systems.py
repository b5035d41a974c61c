"""User systems: loading a factory, validating the description, checking what a rollout returns.

The end-to-end tests write a factory file defining a new system (a damped
mass on a spring, pushed by a force; the simplified model leaves out the
damping and a cubic stiffening the "real" NumPy simulator has) and learn it
through the CLI on tiny budgets: they check the machinery, not the learning.
"""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest
from tiny_budgets import CMA_BUDGET_ARGS

from simpilco.cli import main
from simpilco.errors import ConfigError
from simpilco.learners import LearnerConfig, resume
from simpilco.systems import CostSpec, Rollout, RolloutError, UserSystem, get_system
from simpilco.systems.user_rollout import checked_rollout

FACTORY = """
import os
import numpy as np
import jax.numpy as jnp
from simpilco.systems import CostSpec, UserSystem

def make_system(stiffness=4.0, horizon=10):
    dt = 0.1
    calls = []

    def derivative(x, u):
        return jnp.stack([x[1], -stiffness * x[0] + u[0]])

    def real(policy, seed):
        mode = os.environ.get("SIMPILCO_TEST_ROLLOUT", "ok")
        if mode == "raise":
            raise RuntimeError("the rig's emergency stop is pressed")
        calls.append(seed)
        short = mode == "short" or (mode == "short-second" and len(calls) > 1)
        rng = np.random.default_rng(seed)
        x = np.array([1.0, 0.0]) + 0.05 * rng.standard_normal(2)
        states, controls = [x.copy()], []
        for _ in range(horizon // 2 if short else horizon):
            u = policy(x)
            for _ in range(10):
                acc = -stiffness * x[0] - 0.5 * x[0] ** 3 - 0.3 * x[1] + u[0]
                x = x + 0.01 * np.array([x[1], acc])
            states.append(x + 0.01 * rng.standard_normal(2))
            controls.append(u)
        states = np.array(states)
        if mode == "nan":
            states[-1] = np.nan
        return states, np.array(controls)

    return UserSystem(
        name="spring-mass", dt=dt, horizon=horizon, u_max=3.0,
        init_mean=(1.0, 0.0), init_std=0.05,
        state_names=("x [m]", "v [m/s]"), control_names=("force [N]",),
        cost=CostSpec(np.eye(2), np.zeros(2), 0.5, ()),
        derivative=derivative, rollout=real,
    )
"""

TINY_CLI = [*CMA_BUDGET_ARGS, "--quiet"]  # a user system has no duration to shorten


@pytest.fixture
def factory_file(tmp_path):
    path = tmp_path / "spring_mass.py"
    path.write_text(FACTORY)
    return path


def _tip(D, A=0):
    return CostSpec(np.eye(2, D + 2 * A), np.zeros(2), 0.5, tuple(range(A)))


def _fields(**changes):
    base = dict(
        name="t",
        dt=0.1,
        horizon=5,
        u_max=1.0,
        init_mean=(0.0, 0.0),
        cost=_tip(2),
        derivative=lambda x, u: jnp.stack([x[1], u[0] - x[0]]),
        rollout=lambda policy, seed: None,
    )
    base.update(changes)
    return base


# ---- loading ----------------------------------------------------------------------


def test_factory_file_and_overrides(factory_file):
    system = get_system(f"{factory_file}:make_system", stiffness=2.0)
    assert isinstance(system, UserSystem)
    assert (system.state_dim, system.control_dim, system.horizon) == (2, 1, 10)
    assert system.config.spec == f"{factory_file}:make_system"
    assert system.config.source == str(factory_file.resolve())
    assert system.config.overrides == {"stiffness": 2.0}
    # the simplified model is RK4 on the derivative: a spring of stiffness 2
    x1 = np.asarray(system.simplified_step(jnp.array([1.0, 0.0]), jnp.array([0.0])))
    np.testing.assert_allclose(x1, [np.cos(np.sqrt(2) * 0.1), -np.sqrt(2) * np.sin(0.14142)], 1e-4)
    rollout = system.real_rollout(lambda x: np.array([0.5]), seed=0)
    assert rollout.states.shape == (11, 2) and rollout.times[-1] == pytest.approx(1.0)


def test_module_factory(tmp_path, monkeypatch):
    (tmp_path / "my_robot_pkg").mkdir()
    (tmp_path / "my_robot_pkg" / "__init__.py").write_text("")
    (tmp_path / "my_robot_pkg" / "plant.py").write_text(FACTORY)
    monkeypatch.syspath_prepend(str(tmp_path))
    system = get_system("my_robot_pkg.plant:make_system")
    assert system.name == "spring-mass" and system.config.source == ""


@pytest.mark.parametrize(
    ("spec", "overrides", "message"),
    [
        ("{dir}/missing.py:make_system", {}, "missing.py not found"),
        ("{file}:build", {}, "has no callable 'build'"),
        ("{file}:make_system", {"mass": 1.0}, "does not accept mass"),
        ("no_such_module_xyz:make_system", {}, "cannot import module 'no_such_module_xyz'"),
        ("{dir}/bad.py:make_system", {}, "must return a simpilco.systems.UserSystem"),
        ("{dir}/broken.py:make_system", {}, "importing .*broken.py failed: NameError"),
    ],
)
def test_loading_errors_are_clear(tmp_path, factory_file, spec, overrides, message):
    (tmp_path / "bad.py").write_text("def make_system():\n    return 42\n")
    (tmp_path / "broken.py").write_text("undefined_name\n")
    with pytest.raises(ConfigError, match=message):
        get_system(spec.format(dir=tmp_path, file=factory_file), **overrides)


# ---- validation ---------------------------------------------------------------------


def _not_traceable(x, u):
    return jnp.stack([x[1], float(u[0]) - x[0]])


def _python_if(x, u):
    return x if x[0] > 0 else -x


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"dt": 0.0}, "dt \\(control period, s\\) must be > 0, got 0.0"),
        ({"horizon": 2.5}, "horizon .* must be an integer >= 1"),
        ({"u_max": -1}, "u_max .* must be > 0, got -1.0"),
        ({"init_mean": [[0.0, 1.0]]}, "init_mean must have shape one-dimensional"),
        ({"init_std": (0.1, -1.0)}, "init_std must be >= 0"),
        (
            {"init_std": (0.1, 0.1, 0.1)},
            "init_std must be >= 0 and finite \\(a number or \\(2,\\)\\)",
        ),
        ({"angle_indices": (2,)}, "angle_indices must be distinct integers in \\[0, 2\\)"),
        ({"state_names": ("a",)}, "state_names must have 2 entries"),
        ({"cost": _tip(3)}, "cost.tip_matrix must have shape \\(P, 2\\)"),
        ({"angle_indices": (1,)}, "cost.angle_indices \\(\\) must equal angle_indices \\(1,\\)"),
        ({"step": lambda x, u: x}, "exactly one simplified model.*got derivative, step"),
        ({"derivative": None}, "exactly one simplified model.*got neither"),
        ({"derivative": _not_traceable}, "_not_traceable is not traceable by JAX"),
        ({"derivative": _python_if}, "_python_if is not traceable by JAX"),
        ({"derivative": lambda x, u: x[:1]}, "shape \\(2,\\).*got \\(1,\\)"),
        ({"derivative": lambda x, u: x / 0.0 + jnp.nan}, "non-finite state"),
        ({"rollout": 3}, "rollout must be a callable"),
        ({"success": 0.1}, "success must be a SuccessSpec or a callable"),
        ({"state_limits": (1.0, 0.0)}, "state_limits must be > 0"),
        ({"state_limits": (1.0, 2.0, 3.0)}, "state_limits must be > 0"),
    ],
)
def test_validation_names_the_field(changes, message):
    with pytest.raises(ConfigError, match=message):
        UserSystem(**_fields(**changes))


def test_missing_fields_are_listed():
    with pytest.raises(ConfigError, match="missing required field\\(s\\): dt, cost, rollout"):
        UserSystem(name="t", horizon=5, u_max=1.0, init_mean=(0.0,))


def test_discrete_step_and_success_callable():
    system = UserSystem(
        **_fields(derivative=None, step=lambda x, u: 0.5 * x + u[0], success=lambda r: True)
    )
    x1 = system.simplified_step(jnp.array([1.0, 2.0]), jnp.array([5.0]))  # u clipped to 1
    np.testing.assert_allclose(np.asarray(x1), [1.5, 2.0])
    traj = system.simplified_trajectory(jnp.zeros(2), jnp.zeros((3, 1)))
    assert traj.shape == (4, 2)
    assert system.is_success(Rollout(np.zeros((6, 2)), np.zeros((5, 1)), np.arange(6.0)))


# ---- what a rollout returns -----------------------------------------------------------


def test_checked_rollout_accepts_and_pads():
    states, controls = np.ones((6, 2)), np.zeros(5)
    r = checked_rollout((states, controls), 5, 2, 1, 0.1, "t")
    assert r.controls.shape == (5, 1) and r.times[-1] == pytest.approx(0.5)
    with pytest.warns(RuntimeWarning, match="stopped after 2 of 5 steps"):
        short = checked_rollout((states[:3], controls[:2]), 5, 2, 1, 0.1, "t")
    assert short.states.shape == (6, 2) and np.all(np.isnan(short.states[3:]))
    assert short.times[-1] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("out", "message"),
    [
        (None, "must return a Rollout or \\(states, controls\\[, times\\]\\), got NoneType"),
        ((np.ones((6, 3)), np.zeros((5, 1))), "shape \\(6, 3\\).*expected \\(H\\+1, 2\\)"),
        ((np.ones((5, 2)), np.zeros((5, 1))), "returned 5 states and 5 controls"),
        ((np.ones((8, 2)), np.zeros((7, 1))), "returned 7 steps, more than the horizon H = 5"),
        ((np.ones((6, 2)), np.full((5, 1), np.nan)), "non-finite applied controls"),
        ((np.ones((6, 2)), np.zeros((5, 1)), np.arange(5.0)), "6 states and 5 controls, \\(5,\\)"),
        ((["a"] * 6, np.zeros((5, 1))), "not numeric"),
    ],
)
def test_checked_rollout_rejects_unusable_data(out, message):
    with pytest.raises(RolloutError, match=message):
        checked_rollout(out, 5, 2, 1, 0.1, "t")


def test_a_raising_rollout_is_a_rollout_error():
    def broken(policy, seed):
        raise OSError("serial port closed")

    system = UserSystem(**_fields(rollout=broken))
    with pytest.raises(RolloutError, match="raised OSError: serial port closed.*resume"):
        system.real_rollout(lambda x: 0.0, seed=3)
    with pytest.raises(ConfigError, match="takes no x0"):
        system.real_rollout(lambda x: 0.0, seed=3, x0=np.zeros(2))


# ---- end to end -------------------------------------------------------------------------


@pytest.mark.slow
def test_user_file_learns_end_to_end_and_resumes(tmp_path, factory_file, monkeypatch, capsys):
    """difference learner via the CLI: a crashing rig, resume, an emergency stop."""
    spec, out = f"{factory_file}:make_system", tmp_path / "run"
    argv = ["learn", "--system", spec, "--learner", "difference", "--out", str(out)]

    # the rig fails on the first rollout: a clear error, nothing recorded, the run intact
    monkeypatch.setenv("SIMPILCO_TEST_ROLLOUT", "raise")
    assert main([*argv, "--max-rollouts", "2", "--set", "stiffness=3.0", *TINY_CLI]) == 2
    err = capsys.readouterr().err
    assert "emergency stop is pressed" in err and "resume" in err
    assert list((out / "rollouts").iterdir()) == []
    document = json.loads((out / "config.json").read_text())
    assert document["learner"]["system"] == spec
    assert document["learner"]["system_overrides"] == {"stiffness": 3.0}
    assert document["system"]["config"]["spec"] == spec
    assert document["system"]["config"]["overrides"] == {"stiffness": 3.0}

    # fixed: resume runs the recorded CMA-ES policy; then an emergency stop half-way
    # through the next rollout is recorded as a failed rollout
    monkeypatch.setenv("SIMPILCO_TEST_ROLLOUT", "short-second")
    with pytest.warns(RuntimeWarning, match="stopped after 5 of 10 steps"):
        result = resume(out, quiet=True)
    lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [(m["kind"], m["failed"]) for m in lines] == [("initial", False), ("policy", True)]
    assert result.summary["failed_rollouts"] == 1
    with np.load(out / "rollouts" / "rollout_001.npz") as z:
        assert np.isnan(z["states"][6:]).all() and np.isfinite(z["states"][:6]).all()


def test_nan_states_count_as_failed(factory_file, monkeypatch):
    monkeypatch.setenv("SIMPILCO_TEST_ROLLOUT", "nan")
    system = get_system(f"{factory_file}:make_system")
    rollout = system.real_rollout(lambda x: np.zeros(1), seed=0)
    assert not system.in_bounds(rollout.states) and not system.is_success(rollout)


def test_a_factory_that_rejects_a_value_is_a_one_line_error(tmp_path, capsys):
    """``--set mass=nan`` raised in the factory and ended in a traceback."""
    (tmp_path / "strict.py").write_text(
        "import math\n"
        "def make_system(mass=1.0):\n"
        "    if not math.isfinite(mass):\n"
        "        raise ValueError(f'mass must be finite, got {mass}')\n"
    )
    spec = f"{tmp_path / 'strict.py'}:make_system"
    with pytest.raises(ConfigError, match=r"make_system\(mass=nan\) raised ValueError: mass must"):
        get_system(spec, mass=float("nan"))
    out = tmp_path / "run"
    assert main(["learn", "--system", spec, "--set", "mass=nan", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err and "mass must be finite" in err
    assert not out.exists()


def test_a_factory_file_imports_a_module_beside_it(tmp_path, monkeypatch):
    (tmp_path / "rig_constants.py").write_text("STIFFNESS = 3.0\n")
    (tmp_path / "rig.py").write_text(
        "from rig_constants import STIFFNESS\n"
        + FACTORY.replace("def make_system(stiffness=4.0", "def make_system(stiffness=STIFFNESS")
    )
    monkeypatch.chdir(tmp_path.parent)  # not the file's folder
    monkeypatch.setattr("sys.path", list(__import__("sys").path))
    system = get_system(f"{tmp_path / 'rig.py'}:make_system")
    assert system.name == "spring-mass"


def test_a_file_without_its_factory_says_how_to_name_it(factory_file):
    with pytest.raises(ConfigError, match=r"FILE\.py:FACTORY.*make_system"):
        get_system(str(factory_file))


@pytest.mark.parametrize("learner", ["difference", "residual"])
def test_without_a_goal_state_the_recorded_search_is_the_plain_one_that_runs(factory_file, learner):
    """config.json said cma_anchor: true while the plain CMA-ES ran."""
    from simpilco.learners.loop import resolve_defaults

    config = LearnerConfig.build(learner)
    assert config.to_dict()["cma_anchor"] is True
    no_goal = get_system(f"{factory_file}:make_system")
    assert no_goal.goal_state is None
    assert resolve_defaults(config, no_goal).to_dict()["cma_anchor"] is False
    with_goal = get_system("cartpole")
    assert resolve_defaults(config, with_goal).to_dict()["cma_anchor"] is True


def test_a_system_names_its_time_unit_for_the_summary_and_the_figures(factory_file, tmp_path):
    """Summaries and plots said "s" for a period counted in environment steps."""
    import matplotlib

    matplotlib.use("Agg")
    from simpilco.learners.loop import summarise
    from simpilco.learners.plots import draw_rollout
    from simpilco.runs import RolloutRecord, RunDirectory

    base = get_system(f"{factory_file}:make_system")
    system = UserSystem(**{**_fields(), "time_unit": "steps"})
    assert (base.time_unit, system.time_unit) == ("s", "steps")
    config = LearnerConfig.build("pilco", system="user")
    assert summarise(config, system, [], 1)["time_unit"] == "steps"
    run = RunDirectory.create(tmp_path / "run", config, {"name": "user", "config": {}})
    H, D = system.horizon, system.state_dim
    record = RolloutRecord(0, np.zeros((H + 1, D)), np.zeros((H, 1)), np.arange(H + 1.0),
                           "random", "", False, 0)  # fmt: skip
    fig = draw_rollout(run, system, record)
    assert fig.axes[-1].get_xlabel() == "time (steps)"
