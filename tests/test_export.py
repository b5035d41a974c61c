"""Exported policies: the NumPy evaluator matches the JAX policy and never imports JAX.

The comparison is with the policy as the learner runs it, ``jax.jit(policy.__call__)``
on one state. Agreement is to the rounding of ``sum_i |k_i beta_i|``: with
centres spread over the state space (as learned policies have them, weights
of order 10) that is below 1e-14; with crowded centres the weights reach 1e3
and JAX's own jitted and vmapped evaluations differ by 1e-11, so the test
draws well-spread centres.
"""

from __future__ import annotations

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.cli import main
from simpilco.engine import RBFParams, RBFPolicy
from simpilco.export import EVALUATOR, FORMULA, export_policy, export_run
from simpilco.learners import LearnerConfig, RunDirectory
from simpilco.learners.rundir import RolloutRecord


def _load_evaluator():
    import importlib.util

    spec = importlib.util.spec_from_file_location("numpy_policy_under_test", EVALUATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _random_policy(D, F, angles, N, seed):
    policy = RBFPolicy(state_dim=D, control_dim=F, u_max=2.5, angle_indices=angles, n_centres=N)
    params = policy.init_params(seed, np.zeros(D), 9.0 * np.eye(D))
    rng = np.random.default_rng(seed)
    params = RBFParams(
        params.centres,
        jnp.asarray(rng.standard_normal((N, F))),
        jnp.asarray(0.3 * rng.standard_normal((F, policy.feature_dim))),
    )
    return policy, params


@pytest.mark.parametrize(
    ("D", "F", "angles", "N"),
    [(2, 1, (1,), 20), (4, 1, (3,), 10), (5, 2, (1, 3), 7), (3, 1, (), 5)],
)
def test_numpy_evaluator_matches_the_jax_policy(tmp_path, D, F, angles, N):
    policy, params = _random_policy(D, F, angles, N, seed=D + F)
    path = export_policy(policy, params, tmp_path / "p.npz", system="test")
    evaluator = _load_evaluator().load(path)
    assert np.abs(evaluator.weights).max() < 100.0  # well-spread centres
    states = 3.0 * np.random.default_rng(1).standard_normal((50, D))
    act = jax.jit(policy.__call__)
    expected = np.array([np.asarray(act(params, jnp.asarray(x))) for x in states])
    assert np.max(np.abs(evaluator(states) - expected)) < 1e-12
    one = evaluator(states[0])
    assert one.shape == (F,)
    np.testing.assert_allclose(one, expected[0], atol=1e-12, rtol=0)


def test_evaluator_runs_without_jax_in_a_fresh_interpreter(tmp_path):
    policy, params = _random_policy(2, 1, (1,), 20, seed=0)
    path = export_policy(policy, params, tmp_path / "p.npz")
    state = [0.3, 2.9]
    expected = float(policy(params, jnp.asarray(state))[0])
    script = f"""
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("numpy_policy", {str(EVALUATOR)!r})
mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
u = mod.load({str(path)!r})({state!r})
print(json.dumps({{"u": float(u[0]), "jax": "jax" in sys.modules,
                   "simpilco": any(m.startswith("simpilco") for m in sys.modules)}}))
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result["jax"] is False and result["simpilco"] is False
    assert abs(result["u"] - expected) < 1e-12


def test_evaluator_rejects_another_formula(tmp_path):
    np.savez(tmp_path / "other.npz", formula=np.array("linear/0"))
    with pytest.raises(ValueError, match="formula 'linear/0'"):
        _load_evaluator().load(tmp_path / "other.npz")
    assert _load_evaluator().FORMULA == FORMULA


def _fake_run(tmp_path):
    """A run directory of the built-in pendulum with one optimised-policy rollout."""
    config = LearnerConfig.build(learner="pilco", system="pendulum", max_rollouts=3, plots=False)
    run = RunDirectory.create(tmp_path / "run", config, {"name": "pendulum"})
    policy, params = _random_policy(2, 1, (1,), 20, seed=3)
    H = 40
    data = np.zeros((H + 1, 2)), np.zeros((H, 1)), 0.1 * np.arange(H + 1)
    run.save_rollout(RolloutRecord(0, *data, "random", "", False, 0))
    run.save_arrays("policies/policy_001.npz", dict(params._asdict()))
    run.save_rollout(RolloutRecord(1, *data, "policy", "policies/policy_001.npz", False, 1))
    return run, policy, params


def test_export_command_writes_the_policy_of_a_run(tmp_path, capsys):
    run, policy, params = _fake_run(tmp_path)
    out = tmp_path / "deploy" / "policy.npz"
    assert main(["export", str(run.path), "--out", str(out)]) == 0
    assert "real rollout 1" in capsys.readouterr().out
    evaluator = _load_evaluator().load(out)
    x = np.array([0.1, 3.0])
    assert abs(evaluator(x)[0] - float(policy(params, jnp.asarray(x))[0])) < 1e-12
    with np.load(out) as z:
        assert str(z["system"]) == "pendulum" and int(z["rollout"]) == 1
    assert main(["export", str(run.path), "--out", str(out), "--rollout", "0"]) == 2
    assert "--rollout must be one of 1" in capsys.readouterr().err


def test_export_of_a_run_without_a_policy_is_a_clear_error(tmp_path):
    from simpilco.errors import ConfigError

    config = LearnerConfig.build(learner="pilco", system="pendulum", max_rollouts=3, plots=False)
    RunDirectory.create(tmp_path / "run", config, {})
    with pytest.raises(ConfigError, match="no rollout of a learned policy"):
        export_run(tmp_path / "run", tmp_path / "p.npz")
