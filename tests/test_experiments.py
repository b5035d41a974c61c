"""The benchmark suite: settings, skip/resume of runs, the wall-clock budget and the report.

The fast tests use synthetic run directories (written here through
:class:`~simpilco.runs.RunDirectory`, no learning) and replace the
learning functions the runner calls; the slow test runs ``simpilco
benchmark --quick`` end to end.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cma
import jax
import numpy as np
import pytest
import scipy

import simpilco
from simpilco.cli import main
from simpilco.errors import ConfigError
from simpilco.experiments import BenchmarkSettings, run_benchmark, write_report
from simpilco.experiments import machine as machine_module
from simpilco.experiments import progress as progress_module
from simpilco.experiments import runner as runner_module
from simpilco.experiments import status as status_module
from simpilco.experiments import supervision as supervision_module
from simpilco.experiments import worker as worker_module
from simpilco.experiments.collect import collect
from simpilco.experiments.figures import representative, thesis_coordinates
from simpilco.experiments.statistics import quantile, success_interval
from simpilco.experiments.suite import THESIS
from simpilco.experiments.targets import TARGETS, check_targets
from simpilco.learners import LearnerConfig, RunDirectory
from simpilco.learners.loop import summarise
from simpilco.learners.strategies import strategy
from simpilco.runs import RolloutRecord
from simpilco.systems import get_system


def fake_run(
    path: Path,
    learner: str,
    system_name: str,
    seed: int,
    *,
    to_success: int | None,
    rollouts: int,
    max_rollouts: int,
    seconds: float = 10.0,
    coverage: float | None = None,
    **options,
) -> None:
    """A run directory as a real run leaves it, with made-up rollouts, predictions and metrics;
    ``options`` are further LearnerConfig fields (by default the run stops at its first
    success: ``confirm_rollouts = 0``)."""
    system = get_system(system_name)
    config = LearnerConfig.build(
        learner,
        system=system_name,
        seed=seed,
        max_rollouts=max_rollouts,
        **{"confirm_rollouts": 0, **options},
    )
    document = {"name": system_name, "config": {}, "model_error": dict(system.model_error)}
    run = RunDirectory.create(path, config, document)
    rng = np.random.default_rng(seed)
    H, D, F = system.horizon, system.state_dim, system.control_dim
    times = np.arange(H + 1) * system.dt
    if learner == "difference":
        run.save_arrays(
            "reference.npz",
            {"states": rng.normal(size=(H + 1, D)), "controls": rng.normal(size=(H, F))},
        )
    metrics = []
    for index in range(rollouts):
        kind = "policy" if index > 0 else ("random" if learner == "pilco" else "initial")
        policy_file = f"policies/policy_{index:03d}.npz" if kind == "policy" else ""
        if kind == "policy":
            run.save_arrays(
                policy_file,
                {
                    "predicted_means": rng.normal(size=(H + 1, D)),
                    "predicted_covs": np.broadcast_to(0.01 * np.eye(D), (H + 1, D, D)),
                    "predicted_costs": rng.uniform(size=H + 1),
                },
            )
        states = rng.normal(size=(H + 1, D))
        run.save_rollout(
            RolloutRecord(
                index, states, rng.normal(size=(H, F)), times, kind, policy_file, False, 0
            )
        )
        line = {
            "rollout": index,
            "iteration": index,
            "kind": kind,
            "seed": 0,
            "failed": False,
            "success": to_success is not None and index + 1 >= to_success,
            "realised_cost": 30.0 / (index + 1),
            "interaction_seconds": float(times[-1]),
            "seconds_gp": seconds / 2,
            "seconds_policy": seconds / 4,
            "seconds_other": seconds / 4,
        }
        if coverage is not None and kind == "policy":
            line["coverage_2sigma"] = coverage
        run.append_metrics(line)
        metrics.append(line)
    n_initial = strategy(learner).initial_rollouts(config)
    run.write_summary(summarise(config, system, metrics, n_initial))


def run_path(out: Path, learner: str, system: str, seed: int) -> Path:
    return out / "runs" / learner / system / f"seed{seed}"


# ---- statistics and settings --------------------------------------------------------------


def test_quantile_keeps_runs_without_success_infinite():
    assert quantile([1.0, 2.0, 3.0], 0.5) == 2.0
    assert quantile([1.0, 2.0, 3.0, 4.0], 0.25) == pytest.approx(1.75)
    assert quantile([1.0, 2.0, math.inf], 0.5) == 2.0
    assert quantile([1.0, math.inf, math.inf], 0.5) == math.inf
    assert quantile([1.0, 2.0, math.inf], 0.75) == math.inf
    assert math.isnan(quantile([], 0.5))


def test_the_success_interval_is_wilsons_score_interval():
    """Against scipy's Wilson interval, and its coverage by simulation: a true rate of 0.9
    over 20 runs lies inside the interval in about 95 % of 20,000 simulated benchmarks."""
    from scipy.stats import binomtest

    for k, n in [(0, 5), (3, 5), (5, 5), (19, 20), (20, 20), (7, 13)]:
        expected = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert success_interval(k, n) == pytest.approx((expected.low, expected.high), abs=1e-12)
    rng = np.random.default_rng(0)
    covered = [
        low <= 0.9 <= high
        for low, high in (success_interval(int(k), 20) for k in rng.binomial(20, 0.9, 20_000))
    ]
    assert 0.9 < np.mean(covered) < 0.99  # Wilson's interval is near, not at, its level
    with pytest.raises(ValueError, match="successes <= runs"):
        success_interval(6, 5)


def test_thesis_suite_has_every_configuration_with_its_budget(tmp_path):
    settings = BenchmarkSettings.resolve("thesis", seeds=3, out=tmp_path / "b", workers=2)
    runs = settings.runs()
    assert len(runs) == 6 * 3 * 3  # configurations x (pilco, difference, residual) x seeds
    assert {r.system for r in runs} == set(THESIS)
    assert {r.learner for r in runs} == {"pilco", "difference", "residual"}
    assert {r.max_rollouts for r in runs if r.system.startswith("pendulum")} == {15}
    assert {r.max_rollouts for r in runs if r.system.startswith("cartpole")} == {25}
    assert all(r.options["plots"] is False for r in runs)
    # the thesis counts rollouts and time to the first success: no confirming rollout
    assert all(r.options["confirm_rollouts"] == 0 for r in runs)
    first = runs[0]
    assert Path(first.path) == tmp_path / "b" / "runs" / "pilco" / "pendulum-spring/k100" / "seed0"
    assert "--seeds 3" in settings.command() and "--workers 2" in settings.command()
    assert [THESIS[s].rows["difference"].seconds for s in THESIS] == [212, 410, 602, 218, 405, 2328]


def test_mismatch_suite_runs_the_systems_with_a_wrong_simplified_model(tmp_path):
    settings = BenchmarkSettings.resolve("mismatch", seeds=1, out=tmp_path / "b")
    systems = {r.system for r in settings.runs()}
    assert systems == {"pendulum-mismatch/k100", "cartpole-mismatch/k25"}
    assert all(get_system(name).model_error for name in systems)


def test_baselines_suite_is_pilco_on_pilcos_own_systems(tmp_path):
    runs = BenchmarkSettings.resolve("baselines", seeds=2, out=tmp_path / "b").runs()
    assert {(r.learner, r.system) for r in runs} == {("pilco", "pendulum"), ("pilco", "cartpole")}
    assert len(runs) == 4


def test_a_subset_of_systems_runs_only_those(tmp_path):
    settings = BenchmarkSettings.resolve(
        "thesis", systems="cartpole-band/k25,pendulum-spring/k100", seeds=2, out=tmp_path
    )
    assert [r.system for r in settings.runs()][::6] == ["cartpole-band/k25", "pendulum-spring/k100"]
    assert "--systems cartpole-band/k25,pendulum-spring/k100" in settings.command()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"seeds": 0}, "--seeds must be an integer >= 1, got 0"),
        ({"workers": 0}, "--workers must be an integer >= 1"),
        ({"max_rollouts_pendulum": 1}, "--max-rollouts-pendulum must be an integer >= 2"),
        ({"max_rollouts_cartpole": 1.5}, "--max-rollouts-cartpole must be an integer >= 2"),
        ({"wall_budget": 0}, "--wall-budget must be a number of seconds > 0"),
        (
            {"learners": "pilco,sac"},
            "--learners must be a comma-separated list of pilco, difference",
        ),
        ({"learners": "pilco,pilco"}, "--learners names a learner twice"),
        ({"systems": "cartpole"}, "--systems must be a comma-separated subset of the thesis"),
    ],
)
def test_bad_settings_name_the_option_and_its_range(options, message):
    with pytest.raises(ConfigError, match=message):
        BenchmarkSettings.resolve("thesis", **options)


def test_learner_options_reach_every_run_they_apply_to_and_the_recorded_command(tmp_path):
    settings = BenchmarkSettings.resolve(
        "thesis",
        learners="pilco,residual",
        learner_options=["inducing_inputs=300", "residual_moments=unscented"],
    )
    assert all(r.options["inducing_inputs"] == 300 for r in settings.runs())
    residual = [r for r in settings.runs() if r.learner == "residual"]
    assert residual and all(r.options["residual_moments"] == "unscented" for r in residual)
    assert all("residual_moments" not in r.options for r in settings.runs() if r not in residual)
    command = settings.command()
    assert "--learner-option inducing_inputs=300" in command
    assert "--learner-option 'residual_moments=\"unscented\"'" in command
    assert settings.to_dict()["learner_options"]["inducing_inputs"] == 300


@pytest.mark.parametrize(
    ("given", "message"),
    [
        (["inducing_inputs"], "--learner-option must be NAME=VALUE, got 'inducing_inputs'"),
        (["nope=1"], "--learner-option 'nope' is not a learner option the benchmark can set"),
        (["seed=3"], "--learner-option 'seed' is not a learner option"),
        (["inducing_inputs=-1"], "inducing_inputs must be an integer >= 0, got -1"),
    ],
)
def test_bad_learner_options_name_the_field(given, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        BenchmarkSettings.resolve("thesis", learner_options=given)


def test_a_half_finished_run_made_with_other_options_is_an_error_not_resumed(tmp_path, fake):
    out = tmp_path / "b"
    system = "pendulum-spring/k100"
    path = run_path(out, "pilco", system, 0)
    fake_run(path, "pilco", system, 0, to_success=None, rollouts=1, max_rollouts=3)
    settings = BenchmarkSettings.resolve(
        "quick", learners="pilco", seeds=1, out=out, workers=1,
        learner_options={"inducing_inputs": 300},
    )  # fmt: skip
    [outcome] = run_benchmark(settings, echo=lambda _: None)
    assert outcome.state == "error"
    assert "inducing_inputs is 0 in the run, 300 in this benchmark" in outcome.message
    assert fake.calls == []


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--suite", "nope"], "one of thesis, mismatch, baselines, user, quick, got 'nope'"),
        (["--quick", "--suite", "thesis"], "cannot be combined with --suite thesis"),
        (["--seeds", "-1"], "--seeds must be an integer >= 1, got -1"),
        (["--wall-budget", "-5"], "--wall-budget must be a number of seconds > 0"),
    ],
)
def test_cli_bad_input_exits_2_with_the_field(argv, message, tmp_path, capsys):
    assert main(["benchmark", "--out", str(tmp_path / "b"), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_cli_report_of_a_directory_without_runs_exits_2(tmp_path, capsys):
    assert main(["benchmark-report", str(tmp_path)]) == 2
    assert "not a benchmark directory" in capsys.readouterr().err
    assert main(["benchmark", "--out", str(tmp_path), "--report-only"]) == 2
    assert "not a benchmark directory" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # --report-only runs nothing


# ---- skip, resume and the wall-clock budget ----------------------------------------------


class FakeLearning:
    """Stands in for ``learn`` and ``resume``: records the calls, writes a finished run."""

    def __init__(self, success: bool = True):
        self.calls: list[tuple[str, str, float]] = []
        self.success = success

    def _finish(self, path, learner, system, seed, max_rollouts, should_stop):
        stop = should_stop()
        to_success = 2 if self.success and not stop else None
        rollouts = 1 if stop else (2 if self.success else max_rollouts)
        if not (Path(path) / "config.json").is_file():
            fake_run(Path(path), learner, system, seed, to_success=to_success,
                     rollouts=rollouts, max_rollouts=max_rollouts)  # fmt: skip
        else:
            summary = json.loads((Path(path) / "summary.json").read_text())
            summary.update(success=to_success is not None, rollouts_to_success=to_success,
                           rollouts=rollouts, max_rollouts=max_rollouts)  # fmt: skip
            (Path(path) / "summary.json").write_text(json.dumps(summary))

        class Result:
            pass

        result = Result()
        result.summary = json.loads((Path(path) / "summary.json").read_text())
        return result

    def learn(self, system, learner, seed, path, *, quiet, should_stop, max_rollouts, **options):
        assert quiet and options["plots"] is False
        self.calls.append(("learn", str(path), should_stop()))
        return self._finish(path, learner, system, seed, max_rollouts, should_stop)

    def resume(self, path, *, quiet, should_stop, max_rollouts, heartbeat=None):
        self.calls.append(("resume", str(path), should_stop()))
        config = json.loads((Path(path) / "config.json").read_text())["learner"]
        return self._finish(
            path, config["learner"], config["system"], config["seed"], max_rollouts, should_stop
        )


@pytest.fixture
def fake(monkeypatch):
    learning = FakeLearning()
    monkeypatch.setattr(worker_module, "learn", learning.learn)
    monkeypatch.setattr(worker_module, "resume", learning.resume)
    monkeypatch.setattr(runner_module, "write_report", lambda out: [])
    return learning


def test_each_run_frees_its_compiled_programs_for_the_next(tmp_path, fake, monkeypatch):
    """One process running run after run kept every run's compiled programs, until it
    failed at the kernel's limit of memory maps."""
    import jax

    cleared = []
    monkeypatch.setattr(jax, "clear_caches", lambda: cleared.append(len(fake.calls)))
    settings = BenchmarkSettings.resolve(
        "quick", learners="pilco", seeds=2, out=tmp_path / "b", workers=1
    )
    run_benchmark(settings, echo=lambda _: None)
    assert cleared == [1, 2]  # after each run, before the next


def test_finished_runs_are_skipped_half_finished_resumed_new_learned(tmp_path, fake):
    out = tmp_path / "b"
    settings = BenchmarkSettings.resolve(
        "quick", learners="difference,pilco", seeds=3, out=out, workers=1
    )
    system = "pendulum-spring/k100"
    # seed 0 of difference succeeded; seed 1 has one rollout of three; seed 2 is new
    fake_run(run_path(out, "difference", system, 0), "difference", system, 0,
             to_success=1, rollouts=1, max_rollouts=3)  # fmt: skip
    fake_run(run_path(out, "difference", system, 1), "difference", system, 1,
             to_success=None, rollouts=1, max_rollouts=3)  # fmt: skip
    # pilco seed 0 spent its rollout budget without success: finished too
    fake_run(run_path(out, "pilco", system, 0), "pilco", system, 0,
             to_success=None, rollouts=3, max_rollouts=3)  # fmt: skip
    # pilco seed 1: a crash left its directory without any file
    (run_path(out, "pilco", system, 1) / "rollouts").mkdir(parents=True)
    lines = []
    outcomes = run_benchmark(settings, echo=lines.append)
    called = {
        (kind, Path(path).relative_to(out / "runs").as_posix()) for kind, path, _ in fake.calls
    }
    assert called == {
        ("resume", f"difference/{system}/seed1"),
        ("learn", f"difference/{system}/seed2"),
        ("learn", f"pilco/{system}/seed1"),
        ("learn", f"pilco/{system}/seed2"),
    }
    assert [o.state for o in outcomes] == ["skipped", "finished", "finished"] + [
        "skipped", "finished", "finished"]  # fmt: skip
    assert "6 runs: 2 finished (skipped), 1 to resume, 3 new" in lines[0].splitlines()[1]
    assert any("[6/6 done" in line for line in lines)
    status = json.loads((run_path(out, "difference", system, 1).parent / "seed1.json").read_text())
    assert status["state"] == "finished" and status["max_rollouts"] == 3
    # the same command again does nothing
    fake.calls.clear()
    assert {o.state for o in run_benchmark(settings, echo=lines.append)} == {"skipped"}
    assert fake.calls == []
    recorded = json.loads((out / "benchmark.json").read_text())
    assert len(recorded["invocations"]) == 2
    assert recorded["invocations"][0]["command"] == settings.command()
    assert recorded["invocations"][0]["machine"]["cpu_count"] >= 1


def test_wall_budget_stops_a_run_and_counts_every_session(tmp_path, fake):
    out = tmp_path / "b"
    tight = BenchmarkSettings.resolve(
        "quick", learners="pilco", out=out, workers=1, wall_budget=1e-6
    )
    (outcome,) = run_benchmark(tight, echo=lambda _: None)
    assert outcome.state == "wall_budget"
    assert fake.calls[0][2] is True  # should_stop was already true
    assert not outcome.summary.success and outcome.summary.rollouts == 1
    # its budget is spent: skipped, until the budget is raised
    fake.calls.clear()
    assert run_benchmark(tight, echo=lambda _: None)[0].state == "skipped"
    assert fake.calls == []
    status_path = run_path(out, "pilco", "pendulum-spring/k100", 0).with_name("seed0.json")
    status = json.loads(status_path.read_text())
    status["elapsed_seconds"] = 100.0  # as if the first session had taken 100 s
    status_path.write_text(json.dumps(status))
    raised = BenchmarkSettings.resolve("quick", learners="pilco", out=out, workers=1,
                                       wall_budget=150)  # fmt: skip
    (outcome,) = run_benchmark(raised, echo=lambda _: None)
    assert fake.calls == [("resume", str(run_path(out, "pilco", "pendulum-spring/k100", 0)), False)]
    assert outcome.state == "finished" and outcome.summary.success
    assert json.loads(status_path.read_text())["elapsed_seconds"] >= 100.0
    lower = BenchmarkSettings.resolve("quick", learners="pilco", out=out, workers=1,
                                      wall_budget=50)  # fmt: skip
    fake.calls.clear()
    assert run_benchmark(lower, echo=lambda _: None)[0].state == "skipped"


def test_progress_shows_each_change_of_a_running_run_and_ignores_stale_records(tmp_path):
    settings = BenchmarkSettings.resolve("quick", learners="pilco", out=tmp_path / "b")
    (spec,) = settings.runs()
    lines = []
    progress = progress_module.Progress(total=1, done=0, echo=lines.append)
    status = {"state": "running", "session_started": progress.session - 60}
    status_module.write_json(spec.status_path, status)
    progress.poll([spec])
    assert lines == []  # left "running" by an earlier, killed session
    status_module.write_json(spec.status_path, {**status, "session_started": progress.session})
    progress.poll([spec])
    assert lines[-1].endswith("pilco pendulum-spring/k100 seed 0: started: random controls")
    fake_run(Path(spec.path), "pilco", spec.system, 0, to_success=None, rollouts=1, max_rollouts=3)
    progress.poll([spec])
    progress.poll([spec])
    assert len(lines) == 2 and "1/3 rollouts, last realised cost 30.00" in lines[-1]
    assert lines[-1].startswith("[0/1 done, ")


def test_a_failing_run_is_reported_and_the_suite_goes_on(tmp_path, monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError("GP exploded")

    monkeypatch.setattr(worker_module, "learn", broken)
    out = tmp_path / "b"
    assert main(["benchmark", "--quick", "--out", str(out), "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "RuntimeError: GP exploded" in err
    status = json.loads(
        run_path(out, "difference", "pendulum-spring/k100", 0).with_name("seed0.json").read_text()
    )
    assert status["state"] == "error" and "GP exploded" in status["message"]
    assert (out / "report.md").is_file()


# ---- the report ---------------------------------------------------------------------------


@pytest.mark.parametrize("notes", ["- by hand", "## Notes\n\n- by hand", "## Caveats\n- by hand"])
def test_the_notes_close_the_report_under_one_heading(tmp_path, notes):
    out = tmp_path / "bench"
    k50 = "cartpole-band/k50"
    fake_run(run_path(out, "pilco", k50, 0), "pilco", k50, 0, to_success=5, rollouts=5,
             max_rollouts=25)  # fmt: skip
    (out / "notes.md").write_text(notes + "\n")
    write_report(out)
    report = (out / "report.md").read_text()
    closing = report[report.rindex("\n## ") + 1 :].strip()
    assert closing == (notes if notes.startswith("## ") else "## Notes\n\n" + notes)
    assert report.count("## Notes") == int("Caveats" not in notes)


def test_report_of_learners_without_targets_says_so_instead_of_an_empty_table(tmp_path):
    out = tmp_path / "bench"
    k50 = "cartpole-band/k50"
    fake_run(run_path(out, "pilco", k50, 0), "pilco", k50, 0, to_success=5, rollouts=5,
             max_rollouts=25)  # fmt: skip
    write_report(out)
    report = (out / "report.md").read_text()
    assert "The targets concern none of the learners run here." in report
    assert "| configuration | target | measured | met |" not in report


def test_a_directory_of_several_commands_plans_the_runs_of_all_of_them(tmp_path):
    """20 seeds of one learner and 5 of another into one directory, as the results of a
    suite are gathered: the report counts the runs of both commands, each run once."""
    out = tmp_path / "b"
    k100 = "pendulum-spring/k100"
    commands = [
        BenchmarkSettings.resolve(
            "thesis", learners=learners, seeds=seeds, systems=(k100,), out=out
        ).to_dict()
        for learners, seeds in ((("residual",), 3), (("pilco", "residual"), 2))
    ]
    (out / "runs").mkdir(parents=True)
    (out / "benchmark.json").write_text(
        json.dumps(
            {
                **commands[-1],
                "invocations": [
                    {
                        "command": f"command {i}",
                        "machine": machine_module.machine_info(),
                        "settings": c,
                    }
                    for i, c in enumerate(commands)
                ],
            }
        )
    )
    for learner, seed in (("residual", 0), ("residual", 1), ("residual", 2), ("pilco", 0)):
        fake_run(run_path(out, learner, k100, seed), learner, k100, seed, to_success=1,
                 rollouts=1, max_rollouts=15)  # fmt: skip
    write_report(out)
    assert "**PARTIAL RESULTS: 4 of 5 runs finished.**" in (out / "report.md").read_text()
    fake_run(run_path(out, "pilco", k100, 1), "pilco", k100, 1, to_success=1, rollouts=1,
             max_rollouts=15)  # fmt: skip
    write_report(out)
    assert "PARTIAL RESULTS" not in (out / "report.md").read_text()


def test_report_tables_targets_csv_and_figures(tmp_path):
    out = tmp_path / "b"
    settings = BenchmarkSettings.resolve("thesis", seeds=3, out=out, workers=2)
    k100, k25 = "pendulum-spring/k100", "cartpole-band/k25"
    # k100: difference succeeds in 2, 2, 3 rollouts; pilco in 4, 6 and once never
    for seed, n in enumerate([2, 2, 3]):
        fake_run(run_path(out, "difference", k100, seed), "difference", k100, seed,
                 to_success=n, rollouts=n, max_rollouts=15, seconds=50.0 + seed)  # fmt: skip
    for seed, n in enumerate([4, 6, None]):
        fake_run(run_path(out, "pilco", k100, seed), "pilco", k100, seed, to_success=n,
                 rollouts=n or 15, max_rollouts=15, seconds=300.0)  # fmt: skip
    # k25: difference fails twice in three (misses its targets); no pilco runs
    for seed, n in enumerate([5, None, None]):
        fake_run(run_path(out, "difference", k25, seed), "difference", k25, seed,
                 to_success=n, rollouts=n or 25, max_rollouts=25, seconds=400.0)  # fmt: skip
    # one run still in progress
    fake_run(run_path(out, "pilco", k25, 0), "pilco", k25, 0, to_success=None, rollouts=2,
             max_rollouts=25)  # fmt: skip
    (out / "benchmark.json").write_text(
        json.dumps(
            {
                **settings.to_dict(),
                "invocations": [
                    {  # by a version that recorded neither its number nor its commit
                        "command": settings.command(),
                        "machine": {
                            key: value
                            for key, value in machine_module.machine_info().items()
                            if key not in ("simpilco", "commit")
                        },
                        "settings": settings.to_dict(),
                    },
                    {  # resumed with one worker and a longer wall budget
                        "command": "resumed",
                        "machine": machine_module.machine_info(),
                        "settings": {**settings.to_dict(), "workers": 1, "wall_budget": 9000.0},
                    },
                ],
            }
        )
    )
    (out / "notes.md").write_text("Closing note by hand.")
    written = write_report(out)
    report = (out / "report.md").read_text()

    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10
    summary_keys = json.loads((run_path(out, "pilco", k100, 0) / "summary.json").read_text())
    assert set(summary_keys) <= set(rows[0])
    assert {row["outcome"] for row in rows} == {"success", "rollout budget spent", "in progress"}

    assert "**PARTIAL RESULTS: 9 of 54 runs finished.**" in report
    assert settings.command() in report
    assert "Machine (where the last command ran)" in report
    commit = machine_module.source_commit()
    assert (
        f"simpilco: ?, then {simpilco.__version__}" + (f" (commit {commit})." if commit else ".")
        in report
    )
    devices = jax.devices()  # the last command's machine is this one
    assert f"backend {jax.default_backend()}, {len(devices)} x {devices[0].device_kind})" in report
    assert f"NumPy {np.__version__}, SciPy {scipy.__version__}, cma {cma.__version__}." in report
    assert "Runs at once: 2, then 1 (" in report
    assert f"cart-poles, {settings.wall_budget:g} s, then 9000 s of wall-clock time." in report
    # the thesis' table for k100 beside ours (wall: 2 x 50, 2 x 51, 3 x 52 s)
    assert "| Our Algorithm (thesis, one run) | 2 | 212 s |" in report
    assert "| PILCO (thesis, one run) | 6 | 1306 s |" in report
    assert (
        "| `difference` (here: median [IQR] of 3 seeds) | 1 [1, 1.5] | 102 s [101 s, 129 s] |"
        in (report)
    )
    assert "| `pilco` (here: median [IQR] of 3 seeds) | 5 [4, no success] |" in report
    assert 'thesis section 4.1, table "Stiffness 100 N/m"' in report
    assert "| `difference` | 3 | 3/3 (100 %; 44-100 %) | 2 [2, 2.5] |" in report
    assert "| `pilco` | 3 | 2/3 (67 %; 21-94 %) | 6 [5, no success] |" in report
    # targets: met on k100, missed on k25 and said so
    assert (
        f"| {k100} | `difference` median wall time to success < 212 s (thesis) | 102 s | yes |"
        in report
    )
    assert f"| {k25} | `difference` median learning iterations <= 2 (thesis) with >= 80% " in report
    assert "median iterations: no success; 33% success | **MISSED** |" in report
    # two of three runs failed: the median time to success is that of no success
    assert (
        f"- {k25}: `difference` median wall time to success < 218 s (thesis); measured no success."
        in report
    )
    assert "no pilco runs | not measured |" in report
    assert "- `difference` seed 1: rollout budget spent after 25 rollout(s)" in report
    assert report.rstrip().endswith("Closing note by hand.")

    names = {p.name for p in written}
    assert {
        "pendulum-spring-k100_learning_curves.png",
        "pendulum-spring-k100_difference_seed1.png",  # (2, 100 s), [(2, 102 s)], (3, 156 s)
        "pendulum-spring-k100_pilco_seed1.png",
        "cartpole-band-k25_learning_curves.png",
        "cartpole-band-k25_difference_seed1.png",
    } <= names
    for path in written:
        assert path.is_file() and path.stat().st_size > 0
        assert path.suffix != ".png" or path.read_bytes()[:4] == b"\x89PNG"
    assert "(figures/pendulum-spring-k100_pilco_seed1.png)" in report
    assert "no GP prediction before it" not in report

    # the CLI writes the same report again
    assert main(["benchmark-report", str(out)]) == 0
    assert (out / "report.md").read_text() == report


@pytest.mark.parametrize(
    ("system", "residual", "met"),
    [
        ("pendulum-mismatch/k100", [1, 2, 2], True),  # strictly fewer: 2 < 3
        ("pendulum-mismatch/k100", [3, 3, 3], False),  # equal is not enough on a mismatch
        ("pendulum-spring/k100", [3, 3, 3], True),  # on a thesis configuration it is
        ("pendulum-spring/k100", [3, None, None], False),  # median: no success
    ],
)
def test_residual_targets_compare_with_difference(tmp_path, system, residual, met):
    out = tmp_path / "b"
    for seed, (mine, theirs) in enumerate(zip(residual, [2, 3, 4], strict=True)):
        fake_run(run_path(out, "residual", system, seed), "residual", system, seed,
                 to_success=mine, rollouts=mine or 6, max_rollouts=6)  # fmt: skip
        fake_run(run_path(out, "difference", system, seed), "difference", system, seed,
                 to_success=theirs, rollouts=theirs, max_rollouts=6)  # fmt: skip
    by_learner = {"residual": [], "difference": []}
    for run in collect(out):
        by_learner[run.learner].append(run)
    found = {t: (m, ok) for t, m, ok in check_targets(TARGETS, system, by_learner)}
    rate = sum(n is not None for n in residual) / 3
    assert found["`residual` success rate >= 95%"] == (f"{rate:.0%}", rate >= 0.95)
    median = sorted(n or math.inf for n in residual)[1]
    assert found["`residual` median real rollouts to success <= 2"][1] is (median <= 2)
    relation = "<" if "mismatch" in system else "<="
    measured, ok = found[f"`residual` median real rollouts to success {relation} `difference`'s"]
    assert ok is met
    assert measured.endswith(" vs 3")


def test_residual_targets_on_a_user_system_ask_only_a_success_rate(tmp_path):
    out = tmp_path / "b"
    for seed, count in enumerate([3, 4, None]):
        fake_run(run_path(out, "residual", "mountain-car", seed), "residual", "mountain-car",
                 seed, to_success=count, rollouts=count or 6, max_rollouts=6)  # fmt: skip
    found = {t: (m, ok) for t, m, ok in check_targets(TARGETS, "mountain-car",
                                                      {"residual": collect(out)})}  # fmt: skip
    assert found == {"`residual` success rate >= 90%": ("67%", False)}


@pytest.mark.parametrize(
    ("system", "counts", "target", "measured", "met"),
    [
        ("cartpole", [4, 7, 10], "`pilco` median real rollouts to success <= 8", "7", True),
        ("cartpole", [9, None, 4], "`pilco` median real rollouts to success <= 8", "9", False),
        ("cartpole-band/k25", [5, 15, 3],
         "`pilco` succeeds within 15 real rollouts on every seed", "3 of 3 seeds", True),
        ("cartpole-band/k25", [5, None, 3],
         "`pilco` succeeds within 15 real rollouts on every seed", "2 of 3 seeds", False),
    ],
)  # fmt: skip
def test_pilco_targets(tmp_path, system, counts, target, measured, met):
    out = tmp_path / "b"
    for seed, count in enumerate(counts):
        fake_run(run_path(out, "pilco", system, seed), "pilco", system, seed,
                 to_success=count, rollouts=count or 16, max_rollouts=16)  # fmt: skip
    found = {t: (m, ok) for t, m, ok in check_targets(TARGETS, system, {"pilco": collect(out)})}
    assert found[target] == (measured, met)


def test_representative_seed_andthesis_coordinates(tmp_path):
    out = tmp_path / "b"
    system = "pendulum-spring/k100"
    for seed, n in enumerate([None, 3, 2, 5, 4]):
        fake_run(run_path(out, "pilco", system, seed), "pilco", system, seed, to_success=n,
                 rollouts=n or 6, max_rollouts=6)  # fmt: skip
    assert representative(collect(out)).summary.seed == 4  # 2, 3, [4], 5, none
    assert thesis_coordinates(get_system(system)) == [1]  # phi
    assert thesis_coordinates(get_system("cartpole-band/k25")) == [0, 1, 3, 2]


# ---- end to end ----------------------------------------------------------------------------


@pytest.mark.slow
def test_quick_benchmark_end_to_end(tmp_path, capsys):
    out = tmp_path / "quick"
    assert main(["benchmark", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 runs: 0 finished (skipped), 0 to resume, 2 new" in printed
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert {(r["learner"], r["system"]) for r in rows} == {
        ("pilco", "pendulum-spring/k100"),
        ("difference", "pendulum-spring/k100"),
    }
    report = (out / "report.md").read_text()
    assert (
        "## pendulum-spring/k100" in report and "| Our Algorithm (thesis, one run) | 2 |" in report
    )
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "pendulum-spring-k100_learning_curves.png" in figures
    assert any(name.startswith("pendulum-spring-k100_difference_seed0") for name in figures)
    # again: everything is finished, nothing runs
    assert main(["benchmark", "--quick", "--out", str(out)]) == 0
    assert "2 runs: 2 finished (skipped), 0 to resume, 0 new" in capsys.readouterr().out


class _ThreadPool:
    """An in-process stand-in for ProcessPoolExecutor (same constructor and context use)."""

    def __init__(self, workers, mp_context=None, initializer=None):  # no worker to initialise
        import concurrent.futures

        self.pool = concurrent.futures.ThreadPoolExecutor(workers)

    def __enter__(self):
        return self.pool

    def __exit__(self, *exc):
        self.pool.shutdown(wait=True)


def test_a_broken_worker_pool_restarts_its_runs_then_gives_up(tmp_path, monkeypatch):
    from concurrent.futures.process import BrokenProcessPool

    settings = BenchmarkSettings.resolve(
        "quick", learners="pilco,difference", seeds=1, out=tmp_path / "b", workers=2
    )
    starts: dict[str, int] = {}

    def execute(spec):
        starts[spec.learner] = starts.get(spec.learner, 0) + 1
        if spec.learner == "difference" or starts[spec.learner] == 1:
            raise BrokenProcessPool("a worker died")  # pilco: once; difference: always
        return worker_module.RunOutcome(spec, "finished", None, 1.0)

    monkeypatch.setattr(supervision_module.cf, "ProcessPoolExecutor", _ThreadPool)
    monkeypatch.setattr(supervision_module, "execute", execute)
    monkeypatch.setattr(runner_module, "write_report", lambda out: [])
    lines: list[str] = []
    outcomes = {o.spec.learner: o for o in run_benchmark(settings, echo=lines.append)}
    assert starts == {"pilco": 2, "difference": 1 + supervision_module.POOL_RETRIES}
    assert outcomes["pilco"].state == "finished"
    assert outcomes["difference"].state == "error"
    assert "pool broke" in outcomes["difference"].message
    assert any("start again in a new pool" in line for line in lines)


def test_a_stalled_worker_is_killed_and_a_live_or_stale_one_is_not(tmp_path):
    """The watchdog SIGKILLs the process named by a run's status file when its
    heartbeat is older than the limit, and only for runs of this session."""
    import subprocess
    import sys
    import time

    settings = BenchmarkSettings.resolve(
        "quick", learners="pilco,difference", seeds=1, out=tmp_path / "b"
    )
    stalled, alive = settings.runs()[:2]
    session = time.time()
    workers = [subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])]
    workers.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]))
    try:
        for spec, worker, age in ((stalled, workers[0], 100.0), (alive, workers[1], 1.0)):
            status_module.write_json(
                spec.status_path,
                {"state": "running", "session_started": session, "pid": worker.pid,
                 "heartbeat": time.time() - age},
            )  # fmt: skip
        lines: list[str] = []
        killed = supervision_module.kill_stalled([stalled, alive], session, 50.0, lines.append)
        assert killed == [stalled]
        assert workers[0].wait(timeout=10) == -9
        assert workers[1].poll() is None
        assert "no progress for 100 s (limit 50 s)" in lines[0]
        # A record left by an earlier session (its worker is gone) is not acted on.
        status_module.write_json(
            alive.status_path,
            {"state": "running", "session_started": session - 10, "pid": workers[1].pid,
             "heartbeat": time.time() - 1000},
        )  # fmt: skip
        assert supervision_module.kill_stalled([alive], session, 50.0, lines.append) == []
        assert workers[1].poll() is None
    finally:
        for worker in workers:
            worker.kill()
            worker.wait()


def test_execute_records_heartbeats_while_the_learner_reports_progress(tmp_path, monkeypatch):
    """A progress event rewrites the heartbeat unless one was written within
    ``HEARTBEAT_SECONDS``."""
    import time

    settings = BenchmarkSettings.resolve("quick", learners="pilco", out=tmp_path / "b")
    (spec,) = settings.runs()
    beats = []

    def beat_now(heartbeat, interval):
        monkeypatch.setattr(worker_module, "HEARTBEAT_SECONDS", interval)
        time.sleep(0.01)
        heartbeat()
        beats.append(json.loads(spec.status_path.read_text())["heartbeat"])

    def learn(*args, heartbeat, should_stop, **kwargs):
        beats.append(json.loads(spec.status_path.read_text())["heartbeat"])
        beat_now(heartbeat, 1e9)  # too soon: not written
        beat_now(heartbeat, 0.0)
        raise RuntimeError("stop here")

    monkeypatch.setattr(worker_module, "learn", learn)
    outcome = worker_module.execute(spec)
    assert outcome.state == "error" and "stop here" in outcome.message
    assert beats[0] == beats[1] < beats[2] <= time.time()


def test_the_report_gives_each_learners_share_of_real_states_in_the_predicted_band(tmp_path):
    from simpilco.experiments.collect import collect
    from simpilco.experiments.markdown import detail_table

    out = tmp_path / "b"
    k100 = "pendulum-spring/k100"
    for seed, share in enumerate([0.5, 0.9]):
        fake_run(run_path(out, "pilco", k100, seed), "pilco", k100, seed, to_success=3,
                 rollouts=3, max_rollouts=15, coverage=share)  # fmt: skip
    fake_run(run_path(out, "difference", k100, 0), "difference", k100, 0, to_success=1,
             rollouts=1, max_rollouts=15)  # fmt: skip
    runs = collect(out)
    table = detail_table({learner: [r for r in runs if r.learner == learner]
                          for learner in ("pilco", "difference")})  # fmt: skip
    pilco_row = next(line for line in table if line.startswith("| `pilco`"))
    difference_row = next(line for line in table if line.startswith("| `difference`"))
    assert pilco_row.endswith("| 70 % [60 %, 80 %] |")
    assert difference_row.endswith("| not recorded |")
    assert "| real interaction (s) | wall (s) |" in table[0]


def test_the_report_gives_the_real_interaction_in_the_systems_time_unit(tmp_path):
    """A system whose period is counted in environment steps had its interaction in "s"."""
    from simpilco.experiments.collect import collect
    from simpilco.experiments.markdown import detail_table

    out = tmp_path / "b"
    fake_run(run_path(out, "residual", "mountain-car", 0), "residual", "mountain-car", 0,
             to_success=2, rollouts=2, max_rollouts=6)  # fmt: skip
    (run,) = collect(out)
    table = detail_table({"residual": [run]})
    assert "| real interaction (steps) | wall (s) |" in table[0]
    row = next(line for line in table if line.startswith("| `residual`"))
    assert "| 400 |" in row  # two rollouts of 40 periods of 5 steps


def test_the_machine_record_tells_cpus_of_one_model_name_apart():
    """Two virtual machines both named ``AMD EPYC`` ran the same seed to other costs: the
    record names the first processor's family, model and widest vector instruction set, and
    falls back to the platform's name where ``/proc/cpuinfo`` has none (an ARM board)."""

    def processor(family: int, flags: str) -> str:
        return (f"processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: {family}\n"
                f"model\t\t: 2\nmodel name\t: AMD EPYC\nflags\t\t: fpu {flags} sse2\n")  # fmt: skip

    zen5 = processor(26, "avx avx2 avx512f")
    older = processor(25, "avx avx2")
    described = machine_module.cpu_description(zen5 + "\n" + older, "x86_64")
    assert described == "AMD EPYC (family 26, model 2, AVX-512)"
    assert machine_module.cpu_description(older + "\n" + zen5, "x86_64") == (
        "AMD EPYC (family 25, model 2, AVX2)"
    )
    arm = "processor\t: 0\nFeatures\t: fp asimd neon\nCPU part\t: 0xd0c\n"
    assert machine_module.cpu_description(arm, "aarch64") == "aarch64 (NEON)"
    aarch64 = "processor\t: 0\nFeatures\t: fp asimd evtstrm aes crc32\nCPU part\t: 0xd0c\n"
    assert machine_module.cpu_description(aarch64, "aarch64") == "aarch64 (ASIMD)"
    assert machine_module.cpu_description("", "aarch64") == "aarch64"


def test_the_machine_record_names_the_version_and_the_commit_that_ran(tmp_path):
    """``benchmark.json`` names simpilco's version and the git commit of its source, marked
    ``+`` when tracked files differ from it (checked against git itself, in a copy of this
    checkout with one tracked file changed), and no commit outside a checkout."""
    info = machine_module.machine_info()
    assert info["simpilco"] == simpilco.__version__
    source = Path(machine_module.__file__).resolve().parents[3]
    if shutil.which("git") is None or not (source / ".git").exists():
        pytest.skip("not a git checkout")
    copy = tmp_path / "checkout"
    subprocess.run(["git", "clone", "-q", str(source), str(copy)], check=True)
    copied = copy / "src" / "simpilco" / "experiments" / "machine.py"
    shutil.copy(machine_module.__file__, copied)  # this file as it is, committed there

    def git(*args: str) -> str:
        who = ["-c", "user.name=test", "-c", "user.email=test@example.org"]
        done = subprocess.run(
            ["git", *who, "-C", str(copy), *args], capture_output=True, text=True, check=True
        )
        return done.stdout.strip()

    git("commit", "-q", "--allow-empty", "-am", "the machine record as tested")
    head = git("rev-parse", "--short=12", "HEAD")
    commit_of = f"import runpy; print(runpy.run_path({str(copied)!r})['source_commit']())"

    def commit() -> str:
        done = subprocess.run(
            [sys.executable, "-c", commit_of], capture_output=True, text=True, check=True
        )
        return done.stdout.strip()

    assert commit() == head
    copied.write_text(copied.read_text() + "\n")
    assert commit() == head + "+"
    outside = tmp_path / "installed" / "machine.py"
    outside.parent.mkdir()
    shutil.copy(copied, outside)
    commit_of = commit_of.replace(str(copied), str(outside))
    assert commit() == "None"
