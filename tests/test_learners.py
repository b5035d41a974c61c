"""Learners end to end on tiny budgets: records, determinism, crash safety, bad input.

The budgets are far too small to learn anything; these tests check the
machinery (what is written when, what a resumed run does), not the
learning. Learning itself is checked by the slow end-to-end test at the
bottom and by the benchmarks.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ctrl_c import CLI_MAIN, CTRL_C_ON
from tiny_budgets import BUDGET_ARGS, TINY, TINY_CMA

from simpilco.cli import main
from simpilco.errors import ConfigError
from simpilco.learners import LearnerConfig, learn, open_run, resume
from simpilco.learners.loop import run_centres, run_state
from simpilco.learners.model_fit import gp_padding
from simpilco.runs import read_run, to_json
from simpilco.systems import System, get_system

TINY_CLI = ["--set", "duration=1.0", *BUDGET_ARGS]

REQUIRED_SUMMARY = {
    "learner", "system", "seed", "success", "rollouts_to_success", "learning_iterations",
    "interaction_seconds", "wall_seconds", "gp_seconds", "policy_seconds",
}  # fmt: skip


def _comparable(metrics: list[dict]) -> list[dict]:
    """Metric lines without what legitimately differs between runs (timings)."""
    return [
        {k: v for k, v in m.items() if not k.startswith("seconds") and k != "rebuilt_after_crash"}
        for m in metrics
    ]


def _policies(path: Path) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for file in sorted((path / "policies").glob("*.npz")):
        with np.load(file) as z:
            out[file.name] = {k: z[k] for k in z.files}
    return out


def test_gp_padding_rounds_up_to_whole_rollouts_then_coarser():
    assert gp_padding(40, 40) == 40
    assert gp_padding(41, 40) == 80
    assert gp_padding(8 * 40, 40) == 320
    assert gp_padding(9 * 40, 40) == 400  # quantum of two rollouts past eight
    for n in range(1, 2000, 37):
        padded = gp_padding(n, 40)
        assert n <= padded <= n + max(40, n // 8 + 80)


@pytest.fixture(scope="module")
def difference_run(tmp_path_factory):
    """A two-rollout ``difference`` run on ``pendulum-spring/k100`` with its figures, shared by
    the tests that read what it wrote."""
    out = tmp_path_factory.mktemp("difference") / "run"
    return learn("pendulum-spring/k100", "difference", 0, out, max_rollouts=2, **{
        **TINY_CMA, "plots": True})  # fmt: skip


def test_difference_run_writes_every_record(difference_run):
    result = difference_run
    out = Path(result.run_dir)
    assert (out / "config.json").is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["learner"]["learner"] == "difference"
    assert config["system"]["config"]["k"] == 100.0
    with np.load(out / "reference.npz") as ref:
        assert ref["states"].shape == (11, 2) and ref["controls"].shape == (10, 1)
    assert len(list((out / "rollouts").glob("rollout_*.npz"))) == result.summary["rollouts"]
    lines = [json.loads(s) for s in (out / "metrics.jsonl").read_text().splitlines()]
    assert [m["rollout"] for m in lines] == list(range(result.summary["rollouts"]))
    assert lines[0]["kind"] == "initial" and "cma_generations" in lines[0]
    assert 0 < lines[0]["refine_iterations"] <= TINY_CMA["cma_refine_iterations"]
    assert lines[0]["refine_J_after"] <= lines[0]["refine_J_before"]
    summary = json.loads((out / "summary.json").read_text())
    assert REQUIRED_SUMMARY <= set(summary)
    assert summary["interaction_seconds"] == pytest.approx(summary["rollouts"] * 1.0)
    if summary["rollouts"] == 2:
        assert lines[1]["kind"] == "policy"
        assert {"predicted_J", "lbfgs_iterations", "gp", "n_train"} <= set(lines[1])
        assert (out / "policies" / "policy_001.npz").is_file()
        with (
            np.load(out / "policies" / "policy_001.npz") as p,
            np.load(out / "rollouts" / "rollout_001.npz") as r,
        ):
            var = np.diagonal(p["predicted_covs"], axis1=1, axis2=2)
            noise = np.exp(2 * p["gp_log_noise_std"]) / 2  # two observations per target
            error = np.abs(r["states"] - p["predicted_means"])[1:]
            latent, observed = error <= 2 * np.sqrt(var[1:]), error <= 2 * np.sqrt(var[1:] + noise)
        assert lines[1]["coverage_2sigma_latent"] == pytest.approx(latent.mean())
        assert lines[1]["coverage_2sigma"] == pytest.approx(observed.mean(), abs=1e-9)
        assert lines[1]["coverage_2sigma"] >= lines[1]["coverage_2sigma_latent"]
    assert (out / "figures" / "learning_curve.png").is_file()
    assert (out / "figures" / "rollout_000.png").is_file()


def test_every_line_a_learning_run_writes_round_trips(difference_run):
    """Read back by the run format's records, every file a run wrote is the same text."""
    result = difference_run
    record = read_run(result.run_dir)
    text = (Path(result.run_dir) / "metrics.jsonl").read_text()
    assert "".join(to_json(m.to_json(), indent=None) + "\n" for m in record.metrics) == text
    assert [m.kind for m in record.metrics] == ["initial", "policy"]
    assert record.metrics[1].predicted_cost is not None
    summary_text = (Path(result.run_dir) / "summary.json").read_text()
    assert to_json(record.summary.to_json()) == summary_text


@pytest.mark.slow
def test_same_seed_same_results(tmp_path):
    a = learn("pendulum", "pilco", 3, tmp_path / "a", max_rollouts=3, **TINY)
    b = learn("pendulum", "pilco", 3, tmp_path / "b", max_rollouts=3, **TINY)
    ma = open_run(a.run_dir).load_metrics()
    mb = open_run(b.run_dir).load_metrics()
    assert len(ma) == 3
    assert _comparable(ma) == _comparable(mb)
    pa, pb = _policies(a.run_dir), _policies(b.run_dir)
    assert pa.keys() == pb.keys() and len(pa) == 2
    for name in pa:
        for key in pa[name]:
            np.testing.assert_array_equal(pa[name][key], pb[name][key])
    c = learn("pendulum", "pilco", 4, tmp_path / "c", max_rollouts=3, **TINY)
    mc = open_run(c.run_dir).load_metrics()
    assert _comparable(mc) != _comparable(ma)  # the seed matters


def test_later_gp_fits_start_from_the_previous_optimum(tmp_path, monkeypatch):
    import simpilco.learners.model_fit as model_fit

    starts = []
    original = model_fit.fit_gp

    def recording(*args, **kwargs):
        starts.append(kwargs.get("start"))
        return original(*args, **kwargs)

    monkeypatch.setattr(model_fit, "fit_gp", recording)
    out = tmp_path / "run"
    learn("pendulum", "pilco", 5, out, max_rollouts=3, **TINY)
    assert len(starts) == 2 and starts[0] is None
    with np.load(out / "policies" / "policy_001.npz") as saved:
        for name, value in starts[1]._asdict().items():
            np.testing.assert_array_equal(np.asarray(value), saved["gp_" + name])


@pytest.mark.slow
def test_sparse_gp_takes_over_past_the_inducing_size(tmp_path, monkeypatch):
    """With ``inducing_inputs = 15`` and 10-step pendulum rollouts (20 then 30
    training points; inputs dtheta, sin, cos, u), every policy is optimised
    on the FITC posterior of the inducing inputs saved with it; with 25, the
    first (20 points) on the exact GP."""
    import simpilco.learners.model_fit as model_fit

    used = []
    original = model_fit.fitc_posterior

    def recording(data, hyper, inducing):
        used.append(np.asarray(inducing))
        return original(data, hyper, inducing)

    monkeypatch.setattr(model_fit, "fitc_posterior", recording)
    out = tmp_path / "sparse"
    learn(
        "pendulum", "pilco", 5, out, max_rollouts=4, initial_rollouts=2, inducing_inputs=15, **TINY
    )
    fitted = [m for m in open_run(out).load_metrics() if m["kind"] == "policy"]
    assert [m["n_train"] for m in fitted] == [20, 30]
    assert all(m["sparse_gp"]["inducing_inputs"] == 15 for m in fitted)
    assert len(used) == 2 and used[0].shape == (15, 4)
    for index, inducing in zip((2, 3), used, strict=True):
        with np.load(out / "policies" / f"policy_{index:03d}.npz") as saved:
            np.testing.assert_array_equal(inducing, saved["gp_inducing"])

    out = tmp_path / "mixed"
    learn(
        "pendulum", "pilco", 5, out, max_rollouts=4, initial_rollouts=2, inducing_inputs=25, **TINY
    )
    fitted = [m for m in open_run(out).load_metrics() if m["kind"] == "policy"]
    assert ["sparse_gp" in m for m in fitted] == [False, True]
    with np.load(out / "policies" / "policy_002.npz") as saved:
        assert "gp_inducing" not in saved


def test_rebased_difference_trains_each_rollout_against_its_own_policys_rollout(difference_run):
    """``rebase_reference``: the GP's targets from each real rollout are the change of
    its offset from the simplified model's closed-loop rollout of the policy that made
    it (recomputed here step by step), not from the first policy's reference.
    ``reference_inputs``: the GP's inputs are the thesis' (dtheta, sin, cos, u for the
    spring pendulum) followed by the reference state's features, and the model it
    propagates is told so. Other learners refuse both options. (The model is formed from
    the records of the shared two-rollout run, with those options switched on.)"""
    import dataclasses

    import jax.numpy as jnp

    from simpilco.engine import RBFParams, RBFPolicy
    from simpilco.learners.loop import learning_context, model_of
    from simpilco.learners.progress import Reporter
    from simpilco.learners.strategies import strategy

    run = open_run(difference_run.run_dir)
    system = get_system("pendulum-spring/k100", **run.config.system_overrides)
    ctx = learning_context(run, system, Reporter(quiet=True))
    options = dataclasses.replace(ctx.config.options, rebase_reference=True, reference_inputs=True)
    ctx = dataclasses.replace(ctx, config=dataclasses.replace(ctx.config, options=options))
    learner = strategy("difference")
    records = run.load_rollouts()
    assert [r.kind for r in records] == ["initial", "policy"]
    learned, inputs, targets = model_of(learner, ctx, learner.first_policy(ctx), records)

    policy = RBFPolicy.for_system(system, TINY_CMA["n_centres"])
    with np.load(difference_run.run_dir / "policies" / "policy_001.npz") as saved:
        params = RBFParams(*(jnp.asarray(saved[name]) for name in RBFParams._fields))
    x, second = jnp.asarray(system.init_mean, dtype=float), []
    for _ in range(system.horizon):
        second.append(np.asarray(x))
        x = system.simplified_step(x, policy(params, x))
    second = np.asarray([*second, np.asarray(x)])
    with np.load(difference_run.run_dir / "reference.npz") as stored:
        first = stored["states"]
    assert np.abs(first - second).max() > 1e-3  # the two policies' references differ
    assert targets.shape[0] == 2 * system.horizon
    for record, reference, part in zip(records, (first, second), np.split(targets, 2), strict=True):
        offset = record.states - reference
        np.testing.assert_allclose(part, offset[1:] - offset[:-1], atol=1e-9)
    assert inputs.shape[1] == 4 + 3
    assert learned.model.dynamics(None, ctx.angles).reference_inputs is True
    assert not learner.models_the_reference(ctx.config)
    for option in ("reference_inputs", "rebase_reference"):
        with pytest.raises(ConfigError, match=f"{option} applies to the difference learner"):
            LearnerConfig.build(learner="residual", **{option: True})


def test_a_new_run_records_the_defaults_it_resolved(tmp_path):
    """``n_centres = 0`` and ``policy_iterations = 0`` mean "the default";
    config.json holds the numbers, so a later change of defaults cannot
    change what a resumed run is."""
    tiny = {**TINY, "n_centres": 0, "policy_iterations": 0}
    result = learn(
        "pendulum", "pilco", 1, tmp_path / "run", max_rollouts=2, should_stop=lambda: True, **tiny
    )  # stopped before its first rollout: config.json is written first
    config = open_run(result.run_dir).config
    assert (config.n_centres, config.policy_iterations) == (20, 100)


def test_a_first_success_is_confirmed_by_one_learning_iteration_by_default():
    """By default a run that succeeds at once still trains its model on that rollout and runs
    the improved policy once more; ``confirm_rollouts = 0`` stops at the first success."""
    first_success = [{"rollout": 0, "success": True}]
    assert run_state(LearnerConfig(), first_success) == "running"
    assert run_state(LearnerConfig(), [*first_success, {"rollout": 1, "success": True}]) == (
        "finished"
    )
    assert run_state(LearnerConfig(confirm_rollouts=0), first_success) == "finished"


def _as_if_made_before_n_centres_was_recorded(run_dir: Path) -> None:
    path = run_dir / "config.json"
    document = json.loads(path.read_text())
    document["learner"]["n_centres"] = 0
    path.write_text(json.dumps(document))


def test_resume_of_a_run_made_before_the_defaults_were_recorded_keeps_its_policy_size(tmp_path):
    """An older run's config.json says ``n_centres = 0``: its policy size is
    read from the policies it saved (4 centres here), not from today's default."""
    out = tmp_path / "run"
    learn("pendulum", "pilco", 2, out, max_rollouts=2, **TINY)
    _as_if_made_before_n_centres_was_recorded(out)
    resume(out, quiet=True, max_rollouts=3)
    with np.load(out / "policies" / "policy_002.npz") as saved:
        assert saved["centres"].shape[0] == 4
    # a difference run with only its initial rollout: the size comes from reference.npz
    out = tmp_path / "difference"
    learn("pendulum-spring/k100", "difference", 2, out, max_rollouts=1, **TINY_CMA)
    _as_if_made_before_n_centres_was_recorded(out)
    assert run_centres(open_run(out), get_system("pendulum-spring/k100")) == 4


# The CLI in a child process whose policy optimisation sleeps 0.5 s per evaluation
# (numbers unchanged), so that a signal sent just after it starts lands inside it.
_SLOW_OPTIMISATION = (
    CTRL_C_ON
    + """
import time
import simpilco.learners.policy_search as policy_search
original = policy_search.lbfgs
def slow(value_and_grad, x0, **kw):
    return original(lambda x: (time.sleep(0.5), value_and_grad(x))[1], x0, **kw)
policy_search.lbfgs = slow
"""
    + CLI_MAIN
)


def _spawn_learn(out: Path, seed: int) -> subprocess.Popen:
    cmd = [sys.executable, "-c", _SLOW_OPTIMISATION, "learn", "--system", "pendulum",
           "--learner", "pilco", "--seed", str(seed), "--max-rollouts", "3",
           "--out", str(out), *TINY_CLI]  # fmt: skip
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "200"}
    return subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)


def _wait_for_stage(proc: subprocess.Popen, text: str, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    for line in proc.stderr:
        if text in line:
            return
        if time.monotonic() > deadline:
            break
    proc.kill()
    raise AssertionError(f"the run never reached {text!r}")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_killed_during_policy_optimisation_loses_nothing_and_resumes(tmp_path, sig):
    out = tmp_path / "run"
    proc = _spawn_learn(out, seed=5)
    _wait_for_stage(proc, "rollout 1: policy optimisation")
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert f"simpilco resume {out}" in err
        assert "Traceback" not in err
    else:
        assert proc.returncode == -signal.SIGKILL
    run = open_run(out)
    records = run.load_rollouts()
    assert len(records) == 1, "only the rollout that had returned is on disk"
    assert records[0].states.shape == (11, 2) and np.all(np.isfinite(records[0].states))
    assert len(run.load_metrics()) == 1

    resumed = resume(out, quiet=True)
    assert resumed.summary["rollouts"] == 3
    reference = learn("pendulum", "pilco", 5, tmp_path / "uninterrupted", max_rollouts=3, **TINY)
    assert _comparable(open_run(out).load_metrics()) == _comparable(
        open_run(reference.run_dir).load_metrics()
    )


def test_resume_rebuilds_a_metrics_line_lost_in_a_crash(tmp_path):
    out = tmp_path / "run"
    learn("pendulum", "pilco", 1, out, max_rollouts=2, **TINY)
    path = out / "metrics.jsonl"
    lines = path.read_text().splitlines()
    path.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # torn last line
    result = resume(out, quiet=True, max_rollouts=3)
    metrics = open_run(out).load_metrics()
    assert [m["rollout"] for m in metrics] == [0, 1, 2]
    assert metrics[1]["rebuilt_after_crash"] is True
    assert result.summary["rollouts"] == 3


def test_resume_refuses_a_system_whose_model_error_changed(tmp_path):
    """config.json records the simplified model's error; if the named system's
    error is not what the run was made with, resume stops before touching anything."""
    from simpilco.runs import RunDirectoryError
    from simpilco.systems.registry import MODEL_ERRORS

    out = tmp_path / "run"
    learn("pendulum-mismatch/k100", "pilco", 0, out, max_rollouts=2, **TINY)
    document = json.loads((out / "config.json").read_text())
    assert document["system"]["model_error"] == dict(MODEL_ERRORS["pendulum-mismatch/k100"])
    document["system"]["model_error"]["m"] = 1.1  # as an older definition would have it
    (out / "config.json").write_text(json.dumps(document))
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(RunDirectoryError, match="model_error"):
        resume(out, quiet=True, max_rollouts=3)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_failed_rollout_is_kept_excluded_and_does_not_crash(tmp_path, monkeypatch):
    original = System.real_rollout
    calls = {"n": 0}

    def flaky(self, policy, seed, x0=None):
        rollout = original(self, policy, seed, x0)
        calls["n"] += 1
        if calls["n"] == 2:  # the first optimised policy "breaks the robot"
            from simpilco.systems import Rollout

            states = np.array(rollout.states)
            states[5:] = np.nan
            return Rollout(states, rollout.controls, rollout.times)
        return rollout

    monkeypatch.setattr(System, "real_rollout", flaky)
    out = tmp_path / "run"
    with pytest.warns(RuntimeWarning, match="excluded from GP training"):
        result = learn("pendulum", "pilco", 2, out, max_rollouts=3, **TINY)
    metrics = open_run(out).load_metrics()
    assert metrics[1]["failed"] is True and metrics[1]["success"] is False
    with np.load(out / "rollouts" / "rollout_001.npz") as z:
        assert np.isnan(z["states"]).any() and bool(z["failed"])
    assert metrics[2]["n_train"] == metrics[1]["n_train"] == 10  # the NaN rollout not added
    assert result.summary["failed_rollouts"] == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["learn", "--learner", "sarsa"], "unknown learner 'sarsa'; known learners: pilco"),
        (["learn", "--system", "acrobot"], "unknown system 'acrobot'"),
        (["learn", "--max-rollouts", "0"], "max_rollouts must be an integer >= 1"),
        (["learn", "--learner", "pilco", "--max-rollouts", "1"], "max_rollouts must be >"),
        (["learn", "--policy-iterations", "-2"], "policy_iterations must be an integer >= 0"),
    ],
)
def test_bad_learn_input_is_a_clear_error(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_learn_never_overwrites_an_existing_directory(tmp_path, capsys):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "data.txt").write_text("keep me")
    assert main(["learn", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "data.txt").read_text() == "keep me"
    assert sorted(p.name for p in out.iterdir()) == ["data.txt"]


@pytest.mark.parametrize("content", ["{not json", '{"format": "something-else"}', None])
def test_resume_refuses_corrupt_or_foreign_directories(tmp_path, capsys, content):
    out = tmp_path / "run"
    out.mkdir()
    if content is not None:
        (out / "config.json").write_text(content)
    else:
        (out / "notes.txt").write_text("not a run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_the_options_offer_exactly_the_engines_moment_methods():
    """options.py names them without importing JAX; they must stay the engine's."""
    from simpilco.engine.residual import METHODS
    from simpilco.learners.options import MOMENT_METHODS

    assert MOMENT_METHODS == METHODS


def test_every_registered_learner_provides_the_whole_protocol():
    """Each learner defines every member of ``Learner`` with the protocol's parameters: the
    loop calls them by name, so one missing would fail only when a run reaches it."""
    import inspect

    from simpilco.learners.options import LEARNERS
    from simpilco.learners.strategies import STRATEGIES, Learner

    assert sorted(STRATEGIES) == sorted(LEARNERS)
    members = {
        name: member
        for name, member in vars(Learner).items()
        if not name.startswith("_") and callable(member)
    }
    assert {"check", "first_policy", "learn_model", "improve"} <= set(members)
    for name, learner in STRATEGIES.items():
        assert learner.name == name and learner.first_stage
        for member, declared in members.items():
            defined = getattr(type(learner), member, None)
            assert defined is not None, f"{name} lacks {member}"
            assert list(inspect.signature(defined).parameters) == list(
                inspect.signature(declared).parameters
            ), f"{name}.{member}"


def test_residual_moments_must_be_a_known_method():
    with pytest.raises(ConfigError, match="residual_moments must be one of linearise, unscented"):
        LearnerConfig.build(learner="residual", residual_moments="sigma-points")


def test_config_round_trips_and_rejects_unknown_fields():
    config = LearnerConfig.build(learner="pilco", max_rollouts=4, system_overrides={"k": 1.0})
    assert LearnerConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown learner configuration field"):
        LearnerConfig.from_dict({**config.to_dict(), "colour": "red"})


@pytest.mark.slow
def test_difference_learner_solves_the_spring_pendulum(tmp_path):
    result = learn("pendulum-spring/k100", "difference", 0, tmp_path / "run", quiet=True,
                   plots=False, max_rollouts=15)  # fmt: skip
    assert result.success
    assert result.rollouts_to_success <= 15


@pytest.fixture(scope="module")
def short_pilco_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("damaged") / "run"
    learn("pendulum", "pilco", seed=0, out=out, max_rollouts=2, **TINY)
    return out


@pytest.mark.parametrize("damaged", ["rollouts/rollout_001.npz", "policies/policy_001.npz"])
@pytest.mark.parametrize("command", [["resume", "--max-rollouts", "3"], ["plot"]])
def test_a_damaged_file_is_named_in_one_line_and_nothing_is_touched(
    short_pilco_run, tmp_path, capsys, damaged, command
):
    """A truncated .npz (a copy cut short, a full disk) once raised zipfile.BadZipFile."""
    import shutil

    out = tmp_path / "run"
    shutil.copytree(short_pilco_run, out)
    file = out / damaged
    file.write_bytes(file.read_bytes()[: file.stat().st_size // 2])
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main([command[0], str(out), *command[1:]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert str(file) in err and "damaged" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_the_summary_says_whether_the_run_is_running_stopped_or_spent_its_budget(tmp_path):
    """A killed run's summary read 'success: false' like a finished failure."""
    seen = []

    def should_stop(out=tmp_path / "budget"):
        summary = out / "summary.json"
        seen.append(json.loads(summary.read_text())["state"] if summary.exists() else None)
        return False

    learn(
        "pendulum",
        "pilco",
        seed=0,
        out=tmp_path / "budget",
        max_rollouts=2,
        should_stop=should_stop,
        **TINY,
    )
    assert seen[1:] == ["running"] * (len(seen) - 1) and len(seen) >= 2
    assert json.loads((tmp_path / "budget" / "summary.json").read_text())["state"] == "budget"

    learn(
        "pendulum",
        "pilco",
        seed=0,
        out=tmp_path / "stopped",
        max_rollouts=3,
        should_stop=lambda: (tmp_path / "stopped" / "rollouts" / "rollout_001.npz").exists(),
        **TINY,
    )
    summary = json.loads((tmp_path / "stopped" / "summary.json").read_text())
    assert (summary["state"], summary["rollouts"]) == ("stopped", 2)


def test_an_interrupted_run_says_so_and_resume_of_a_spent_run_says_it_is_done(
    tmp_path, monkeypatch, capsys
):
    import simpilco.learners.policy_search as policy_search

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "run"
    monkeypatch.setattr(policy_search, "lbfgs", interrupt)
    argv = ["learn", "--system", "pendulum", "--learner", "pilco", "--out", str(out)]
    assert main([*argv, "--max-rollouts", "2", "--quiet", *TINY_CLI]) == 130
    assert json.loads((out / "summary.json").read_text())["state"] == "interrupted"
    monkeypatch.undo()
    assert main(["resume", str(out), "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["state"] == "budget"
    capsys.readouterr()
    assert main(["resume", str(out)]) == 0
    err = capsys.readouterr().err
    assert "nothing to do" in err and "--max-rollouts" in err
