"""A ``simpilco benchmark`` stopped by a signal leaves no worker process writing its runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from simpilco.experiments import BenchmarkSettings
from simpilco.experiments import status as status_module


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie nobody reaps has ended too)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"


@pytest.mark.parametrize(
    "sig", [pytest.param("SIGTERM", marks=pytest.mark.slow), "SIGKILL"]
)  # SIGTERM: about 45 s here, the command waiting for its worker to stop
def test_a_benchmark_stopped_by_a_signal_leaves_no_worker_writing_its_run(tmp_path, sig):
    """``kill`` (SIGTERM) to ``simpilco benchmark`` used to end it alone, its worker process
    going on writing the run without it. Now the worker stops too, its run records
    ``interrupted`` (it resumes later), and the command exits 143 with the way to continue.
    Killed outright (SIGKILL), the command cannot stop it: the worker stops by itself, and
    does not start the run its pool had queued for it."""
    out = tmp_path / "b"  # three runs on two workers: one waits in the pool's queue
    specs = BenchmarkSettings.resolve("quick", learners="pilco", seeds=3, out=out).runs()
    spec = specs[0]
    cmd = [sys.executable, "-m", "simpilco.cli", "benchmark", "--quick", "--learners", "pilco",
           "--seeds", "3", "--workers", "2", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    worker, deadline = None, time.monotonic() + 180
    try:
        while worker is None and time.monotonic() < deadline and proc.poll() is None:
            status = status_module.load_status(spec)
            worker = status.get("pid") if status.get("state") == "running" else None
            time.sleep(0.2)
        assert worker is not None and worker != proc.pid, "the run never started in a worker"
        proc.send_signal(getattr(signal, sig))
        # The worker holds the command's stderr open too: this waits for both to end.
        _, err = proc.communicate(timeout=120)
        if sig == "SIGTERM":
            assert proc.returncode == 143, err
            assert "interrupted; continue with: simpilco benchmark" in err
            assert "Traceback" not in err
        else:
            assert proc.returncode == -signal.SIGKILL
        deadline = time.monotonic() + 60
        while not _gone(worker) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _gone(worker), "the worker went on without the command"
        assert status_module.load_status(spec)["state"] == "interrupted"
        time.sleep(3.0)  # long enough for a worker to start the queued run
        for other in specs:
            status = status_module.load_status(other)
            assert status.get("state") != "running" or _gone(status["pid"]), other.label
    finally:  # a failing check leaves no process behind
        proc.kill()
        if worker is not None and not _gone(worker):
            os.kill(worker, signal.SIGKILL)
