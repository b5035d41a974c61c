"""A ``simpilco benchmark`` stopped by a signal leaves no worker process writing its runs."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ctrl_c import CLI_MAIN, CTRL_C_ON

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


_SENDER = """
import os, signal, time
from simpilco import interrupts


class Collected:  # sends a signal from __del__, where Python drops an exception raised
    def __init__(self, signum):
        self.signum = signum

    def __del__(self):
        os.kill(os.getpid(), self.signum)
        for _ in range(10**5):
            pass
"""

_WORKER_SIGNALS = """
interrupts.stop_with_parent()
os.kill(os.getpid(), signal.SIGINT)  # ignored: Ctrl-C is the supervisor's to handle
time.sleep(0.2)
with interrupts.worker_task():
    Collected(signal.SIGTERM)  # collected at once: the SIGTERM lands in __del__
    try:
        interrupts.raise_if_stopping()
    except interrupts.Terminated:
        print("raised again", flush=True)
    time.sleep(0.2)  # its second delivery finds it raised
    os.kill(os.getpid(), signal.SIGTERM)  # a second SIGTERM while the run records its state
    time.sleep(0.2)
    print("recorded", flush=True)
os.kill(os.getpid(), signal.SIGTERM)  # between tasks: the worker ends
time.sleep(5)
print("still alive")
"""

_COMMAND_SIGNALS = """
with interrupts.interrupt_signals():
    try:
        Collected(signal.SIGINT)  # the Ctrl-C lands in __del__ and is sent again
        time.sleep(5)
    except KeyboardInterrupt:
        print("sent again", flush=True)
with interrupts.interrupt_signals():
    Collected(signal.SIGINT)
    try:
        interrupts.raise_if_stopping()
    except interrupts.Terminated:
        print("SIGTERM?", flush=True)
    except KeyboardInterrupt:
        print("raised again", flush=True)
interrupts.raise_if_stopping()  # forgotten once the block has ended
print("forgotten", flush=True)
signal.signal(signal.SIGINT, signal.SIG_IGN)  # a background job's Ctrl-C stays ignored
with interrupts.interrupt_signals():
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.2)
    print("ignored", flush=True)
"""


def _run_script(body: str) -> subprocess.CompletedProcess:
    """``body`` after :data:`_SENDER`, in a new interpreter with Ctrl-C on; its output."""
    return subprocess.run(
        [sys.executable, "-c", CTRL_C_ON + _SENDER + body],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_a_commands_ctrl_c_is_not_lost_where_python_drops_exceptions():
    """A command's Ctrl-C that lands in ``__del__`` (or a garbage-collection callback such as
    JAX's), where Python would print "Exception ignored" and drop it, is sent again a moment
    later, and raised where the command polls should that come first; it is forgotten when
    the command ends, and a process that ignores SIGINT (a background job) goes on ignoring
    it."""
    proc = _run_script(_COMMAND_SIGNALS)
    assert proc.stdout.splitlines() == ["sent again", "raised again", "forgotten", "ignored"], (
        proc.stderr
    )
    assert "Exception ignored" not in proc.stderr
    assert proc.returncode == 0, proc.stderr


def test_a_workers_sigterm_survives_a_dropped_exception_and_sigint_is_ignored():
    """A pool worker ignores SIGINT; inside a task a SIGTERM that lands in ``__del__`` is
    raised at the run's next progress event (once: its second delivery, and the pool's
    SIGTERM while the run records its state, raise nothing), and between tasks a SIGTERM
    ends the worker with 143."""
    proc = _run_script(_WORKER_SIGNALS)
    assert proc.stdout.split() == ["raised", "again", "recorded"], proc.stderr
    assert "Exception ignored" not in proc.stderr
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr


@pytest.mark.parametrize(
    "sig", [pytest.param("SIGTERM", marks=pytest.mark.slow), "SIGINT", "SIGKILL"]
)  # SIGTERM, SIGINT: 30-50 s here, the command waiting for its workers to stop
def test_a_benchmark_stopped_by_a_signal_leaves_no_worker_writing_its_run(tmp_path, sig):
    """``kill`` (SIGTERM) to ``simpilco benchmark`` used to end it alone, its worker process
    going on writing the run without it. A Ctrl-C at the terminal (SIGINT to the whole process
    group) used to stop the running runs while a worker started the run its pool had queued,
    and the command waited for that run. Now the workers stop, their runs record
    ``interrupted`` (they resume later), none starts a queued run, and the command exits 143
    (130) with the way to continue. Killed outright (SIGKILL), the command cannot stop them:
    the workers stop by themselves, and do not start the run their pool had queued."""
    out = tmp_path / "b"  # three runs on two workers: one waits in the pool's queue
    specs = BenchmarkSettings.resolve("quick", learners="pilco", seeds=3, out=out).runs()
    spec = specs[0]
    cmd = [sys.executable, "-c", CTRL_C_ON + CLI_MAIN, "benchmark", "--quick", "--learners",
           "pilco", "--seeds", "3", "--workers", "2", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    worker, deadline = None, time.monotonic() + 180
    try:
        while worker is None and time.monotonic() < deadline and proc.poll() is None:
            status = status_module.load_status(spec)
            worker = status.get("pid") if status.get("state") == "running" else None
            time.sleep(0.2)
        assert worker is not None and worker != proc.pid, "the run never started in a worker"
        if sig == "SIGINT":  # the terminal's Ctrl-C: every process of the group
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(getattr(signal, sig))
        # The workers hold the command's stderr open too: this waits for all to end.
        _, err = proc.communicate(timeout=120)
        if sig == "SIGKILL":
            assert proc.returncode == -signal.SIGKILL
        else:
            assert proc.returncode == 128 + getattr(signal, sig), err
            assert "interrupted; continue with: simpilco benchmark" in err
            assert "Traceback" not in err
        deadline = time.monotonic() + 60
        while not _gone(worker) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _gone(worker), "the worker went on without the command"
        time.sleep(3.0)  # long enough for a worker to start the queued run
        states = [status_module.load_status(s).get("state") for s in specs]
        # the second run may not have started yet; the third waited in the pool's queue
        assert states[0] == "interrupted" and states[1] in (None, "interrupted"), states
        assert states[2] is None, "a worker started the queued run"
    finally:  # a failing check leaves no process behind
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
