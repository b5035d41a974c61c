"""``simpilco benchmark --ray``: the suite's runs as tasks on a (here local) Ray cluster.

The cluster is ``ray.init(num_cpus=2)`` in this process; the runs are real
(the quick suite's ``pilco`` run on tiny budgets), and one worker is killed
with SIGKILL in the middle of its run, which Ray's retry must complete from
the run directory.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from simpilco.errors import ConfigError
from simpilco.experiments import BenchmarkSettings, run_benchmark
from simpilco.experiments.status import load_status
from simpilco.runs import read_run

ray = pytest.importorskip("ray")

TINY = {"policy_iterations": 3, "gp_iterations": 10, "gp_restarts": 0, "n_centres": 4}


@pytest.fixture(scope="module")
def local_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _kill_once_it_has_a_rollout(spec, killed: list, stop: threading.Event) -> None:
    first = Path(spec.path) / "rollouts" / "rollout_000.npz"
    while not stop.is_set():
        pid = load_status(spec).get("pid")
        if first.exists() and isinstance(pid, int) and pid != os.getpid():
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            return
        time.sleep(0.1)


def test_a_suite_runs_on_ray_and_a_killed_worker_is_completed_by_the_retry(tmp_path, local_cluster):
    settings = BenchmarkSettings.resolve(
        "quick", learners="pilco", out=tmp_path / "bench", ray_address="auto",
        learner_options=TINY, max_rollouts_pendulum=2,
    )  # fmt: skip
    (spec,) = settings.runs()
    killed: list[int] = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_once_it_has_a_rollout, args=(spec, killed, stop))
    killer.start()
    lines: list[str] = []
    try:
        (outcome,) = run_benchmark(settings, echo=lines.append, poll_seconds=0.5)
    finally:
        stop.set()
        killer.join()
    assert len(killed) == 1, lines
    assert outcome.state == "finished", (outcome.message, lines)
    status = load_status(spec)
    assert status["state"] == "finished" and status["pid"] != killed[0]
    run = read_run(spec.path)
    indices = [m.rollout for m in run.metrics]
    assert indices == list(range(len(indices))) and run.summary.state in ("finished", "budget")
    assert any("Ray cluster" in line for line in lines)
    assert "Runs as Ray tasks of 1 CPU(s) each" in (tmp_path / "bench" / "report.md").read_text()
    assert "--ray auto --ray-cpus 1" in settings.command()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"ray_address": "auto", "workers": 2}, "--workers sets the local process pool"),
        ({"ray_cpus": 2.0}, "--ray-cpus applies to --ray runs only"),
        ({"ray_address": "auto", "ray_cpus": 0}, "--ray-cpus must be a number of CPUs > 0"),
    ],
)
def test_ray_settings_name_the_option(tmp_path, options, message):
    with pytest.raises(ConfigError, match=message):
        BenchmarkSettings.resolve("quick", out=tmp_path, **options)
