"""The run directory's one owner: typed records that round-trip what the learners
write (text and key order included), the read-only loader and what it tolerates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from simpilco.learners import LearnerConfig
from simpilco.learners.loop import summarise
from simpilco.runs import (
    MetricsLine,
    RolloutRecord,
    RunDirectory,
    RunDirectoryError,
    RunSummary,
    read_run,
    run_directories,
    to_json,
)
from simpilco.systems import get_system

COMMON = {
    "rollout": 1,
    "iteration": 1,
    "kind": "policy",
    "seed": 11,
    "failed": False,
    "success": False,
    "realised_cost": 31.5,
    "interaction_seconds": 3.0,
}
RANDOM = {**COMMON, "rollout": 0, "iteration": 0, "kind": "random"}
RANDOM.update(seconds_gp=0.0, seconds_policy=0.0, seconds_other=0.25)
INITIAL = {**COMMON, "rollout": 0, "iteration": 0, "kind": "initial", "cma_generations": 4}
INITIAL.update(cma_cost=2.5, refine_J_before=30.0, refine_J_after=28.0, refine_iterations=3)
INITIAL.update(seconds_policy=4.0, seconds_gp=0.0, seconds_other=1.5)
POLICY = {**COMMON, "predicted_J": 29.25, "lbfgs_iterations": 3, "lbfgs_restarts": 0}
POLICY.update(lbfgs_message="done", n_train=60)
POLICY["gp"] = {"lengthscales": np.array([[1.0, 2.0]]), "log_likelihood": -3.5}
POLICY.update(seconds_gp=2.0, seconds_policy=5.0, replan={"cma_seconds": 1.0})
POLICY["seconds_other"] = 0.5
REBUILT = {**RANDOM, "rebuilt_after_crash": True}


def make_run(path: Path, lines: list[dict]) -> RunDirectory[LearnerConfig]:
    config = LearnerConfig(learner="difference", system="pendulum-spring/k100", seed=3)
    run = RunDirectory.create(path, config, {"name": "pendulum-spring/k100", "config": {}})
    for line in lines:
        run.append_metrics(line)
    return run


@pytest.mark.parametrize("line", [RANDOM, INITIAL, POLICY, REBUILT], ids=lambda d: d["kind"])
def test_a_metrics_line_round_trips_to_the_same_text(tmp_path, line):
    run = make_run(tmp_path / "run", [line])
    text = (run.path / "metrics.jsonl").read_text()
    (record,) = read_run(run.path).metrics
    assert to_json(record.to_json(), indent=None) + "\n" == text
    assert MetricsLine.from_json(record.to_json()) == record
    assert record.success is False and record.seed == line["seed"]
    assert record.predicted_cost == line.get("predicted_J")
    assert "seconds_gp" not in record.details and "predicted_J" not in record.details


def test_a_new_metrics_line_puts_details_before_the_seconds():
    line = MetricsLine(0, 0, "random", 1, False, True, 2.0, 3.0, 0.5, 0.25, 0.125,
                       details={"n_train": 5})  # fmt: skip
    assert list(line.to_json()) == [*COMMON, "n_train", "seconds_gp", "seconds_policy",
                                    "seconds_other"]  # fmt: skip
    with_j = MetricsLine(**{**line.__dict__, "predicted_cost": 1.5})
    assert list(with_j.to_json())[8:10] == ["predicted_J", "n_train"]
    assert MetricsLine.from_json(with_j.to_json()) == with_j


def test_the_summary_round_trips_what_the_loop_writes(tmp_path):
    run = make_run(tmp_path / "run", [INITIAL, POLICY])
    system = get_system("pendulum-spring/k100")
    run.write_summary(summarise(run.config, system, [INITIAL, {**POLICY, "success": True}], 1))
    text = (run.path / "summary.json").read_text()
    summary = read_run(run.path).summary
    assert to_json(summary.to_json()) == text
    assert RunSummary.from_json(summary.to_json()) == summary
    assert summary.rollouts_to_success == 2 and summary.learning_iterations == 1
    assert summary.wall_seconds == pytest.approx(4.0 + 1.5 + 2.0 + 5.0 + 0.5)


def test_read_run_of_a_running_run(tmp_path):
    run = make_run(tmp_path / "run", [RANDOM])
    with open(run.path / "metrics.jsonl", "a") as f:
        f.write('{"rollout": 1, "iter')  # torn by a crash while appending
    states, controls, times = np.zeros((3, 2)), np.ones((2, 1)), np.arange(3.0)
    run.save_rollout(RolloutRecord(0, states, controls, times, "random", "", False, 7))
    record = read_run(run.path)
    assert record.summary is None and len(record.metrics) == 1
    assert record.learner["seed"] == 3 and record.system["name"] == "pendulum-spring/k100"
    (rollout,) = record.rollouts()
    assert rollout.seed == 7 and np.array_equal(rollout.controls, controls)


def test_run_directories_finds_a_run_itself_and_every_run_of_a_benchmark(tmp_path):
    seeds = [
        tmp_path / "runs" / "residual" / "pendulum-spring" / "k100" / f"seed{s}" for s in (1, 0)
    ]
    for path in seeds:
        make_run(path, [RANDOM])
    (tmp_path / "runs" / "seed0.json").write_text("{}")  # a runner's state file, not a run
    assert run_directories(tmp_path) == sorted(seeds)
    assert run_directories(seeds[0]) == [seeds[0]]
    assert run_directories(tmp_path / "missing") == []


def test_a_line_missing_a_field_is_an_error_naming_it(tmp_path):
    line = dict(RANDOM)
    del line["realised_cost"]
    run = make_run(tmp_path / "run", [RANDOM, line])
    with pytest.raises(RunDirectoryError, match="line 2 is corrupt: missing 'realised_cost'"):
        read_run(run.path)


def test_model_error_of_a_run_recorded_before_it_was_kept(tmp_path):
    config = LearnerConfig(learner="residual", system="pendulum-mismatch/k100")
    old = RunDirectory.create(tmp_path / "old", config, {"name": config.system, "config": {}})
    assert read_run(old.path).model_error == dict(get_system(config.system).model_error) != {}
    kept = RunDirectory.create(tmp_path / "new", config, {"model_error": {"mass": 0.5}})
    assert read_run(kept.path).model_error == {"mass": 0.5}


def test_open_rebuilds_the_config_with_the_parser_given(tmp_path):
    run = make_run(tmp_path / "run", [])
    opened = RunDirectory.open(run.path, LearnerConfig.from_dict)
    assert opened.config == run.config and opened.system_config == run.system_config
    seen = []
    RunDirectory.open(run.path, lambda document: seen.append(document) or document)
    assert seen == [json.loads((run.path / "config.json").read_text())["learner"]]

    def needs_a_field(document):
        return document["no_such_field"]

    with pytest.raises(RunDirectoryError, match="is corrupt: missing 'no_such_field'"):
        RunDirectory.open(run.path, needs_a_field)
    (run.path / "config.json").write_text('{"format": "other"}')
    with pytest.raises(RunDirectoryError, match="not a simpilco run configuration"):
        read_run(run.path)


def test_band_coverage_is_the_share_of_states_inside_the_predicted_band_by_monte_carlo():
    from simpilco.learners.recording import band_coverage

    rng = np.random.default_rng(0)
    H, D = 400, 3
    means = rng.standard_normal((H + 1, D))
    scales = rng.uniform(0.1, 2.0, (H + 1, D))
    covs = np.stack([np.diag(s**2) for s in scales])
    states = means + scales * rng.standard_normal((H + 1, D))
    # the 2-sigma mass of a Gaussian, 0.9545; 1200 samples: standard error about 0.006
    assert band_coverage(states, means, covs) == pytest.approx(0.9545, abs=0.02)
    assert band_coverage(states, means, covs / 100) < 0.3  # an overconfident prediction
    assert band_coverage(means, means, covs) == 1.0
    padded = states.copy()
    padded[200:] = np.nan  # a failed rollout: only the finite states count
    full = band_coverage(states[:200], means[:200], covs[:200])
    assert band_coverage(padded, means, covs) == pytest.approx(full)
    assert band_coverage(np.full_like(states, np.nan), means, covs) is None


def test_the_band_of_an_observed_state_adds_the_noise_variance_to_the_latent_band():
    """A recorded state is the latent one plus noise: judged against the latent band alone,
    even an exact prediction looks overconfident; widened by the noise it covers 95 %."""
    from simpilco.learners.recording import band_coverage

    rng = np.random.default_rng(1)
    H, D = 400, 3
    means = rng.standard_normal((H + 1, D))
    latent_sd = np.geomspace(1e-4, 0.3, H + 1)[:, None] * np.ones(D)  # shrinks near a goal
    noise_sd = np.array([0.01, 0.05, 0.2])
    covs = np.stack([np.diag(s**2) for s in latent_sd])
    latent = means + latent_sd * rng.standard_normal((H + 1, D))
    observed = latent + noise_sd * rng.standard_normal((H + 1, D))
    assert band_coverage(latent, means, covs) == pytest.approx(0.9545, abs=0.02)
    assert band_coverage(observed, means, covs, noise_sd**2) == pytest.approx(0.9545, abs=0.02)
    assert band_coverage(observed, means, covs) < 0.8
