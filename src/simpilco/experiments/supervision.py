"""Runs over a pool of ``spawn``-ed worker processes, watched for stalls.

JAX is not fork-safe, so workers are started with the ``spawn`` method. A
worker whose run shows no progress for :data:`STALL_SECONDS` is killed; a
killed or crashed worker breaks its pool, whose runs start again in a new
one and resume from their run directories. On Ctrl-C or a SIGTERM to the
supervising process (:mod:`simpilco.interrupts`) the supervisor stops every
worker with SIGTERM: a worker's run records ``interrupted`` and the worker
exits, taking no run its pool had queued for it. A worker whose supervisor was
killed outright stops by itself. None goes on writing its run without the
command that started it.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool

from simpilco.experiments.progress import Progress
from simpilco.experiments.settings import RunSpec
from simpilco.experiments.status import load_status
from simpilco.experiments.worker import RunOutcome, execute
from simpilco.interrupts import (
    exit_code,
    orphaned,
    raise_if_stopping,
    stop_with_parent,
    worker_task,
)

__all__ = [
    "POOL_RETRIES",
    "STALL_SECONDS",
    "kill_stalled",
    "run_in_pools",
    "stalled_runs",
]

STALL_SECONDS = 1200.0
"""A worker whose run shows no progress event for this long is killed (its run
resumes in a new pool). Longer than any stage without events measured so far
(a cart-pole GP training, a few minutes); a worker once hung for 13 minutes
inside XLA with every thread waiting on a futex."""


def _running_now(running: Iterable[RunSpec], session: float) -> Iterable[tuple[RunSpec, dict]]:
    """``(run, its status)`` of every run whose status says a worker of this session (started
    at ``session``) runs it; a record of an earlier session names a worker that is gone."""
    for spec in running:
        status = load_status(spec)
        if status.get("state") == "running" and status.get("session_started", 0) >= session:
            yield spec, status


def _signal_worker(status: dict, sig: signal.Signals) -> int | None:
    """Send ``sig`` to the worker process a run's status names; its pid, or ``None`` when the
    status names no other live process."""
    pid = status.get("pid")
    if not isinstance(pid, int) or pid == os.getpid():
        return None
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        return None
    return pid


def stalled_runs(
    running: Iterable[RunSpec], session: float, stall_seconds: float
) -> list[tuple[RunSpec, dict, float]]:
    """``(run, its status, seconds since its heartbeat)`` of every run of this session
    (started at ``session``) whose heartbeat is older than ``stall_seconds``."""
    now = time.time()
    late = []
    for spec, status in _running_now(running, session):
        silent = now - status.get("heartbeat", now)
        if silent > stall_seconds:
            late.append((spec, status, silent))
    return late


def kill_stalled(
    running: Iterable[RunSpec], session: float, stall_seconds: float, echo: Callable[[str], None]
) -> list[RunSpec]:
    """SIGKILL the worker of every run of :func:`stalled_runs`; returns those runs.
    Killing breaks the pool, whose runs then resume from disk (:func:`run_in_pools`)."""
    killed = []
    for spec, status, silent in stalled_runs(running, session, stall_seconds):
        pid = _signal_worker(status, signal.SIGKILL)
        if pid is None:
            continue
        echo(
            f"{spec.label}: no progress for {silent:.0f} s (limit {stall_seconds:.0f} s); "
            f"killed its worker (pid {pid}), it resumes from its run directory"
        )
        killed.append(spec)
    return killed


def _execute_in_worker(spec: RunSpec) -> RunOutcome:
    """:func:`~simpilco.experiments.worker.execute` in a pool's worker. Once the worker's parent
    is gone it exits: before a run (the pool may have queued one for it) and after one (the
    run has recorded its state; nobody is left to take the outcome). A run stopped by a signal
    has recorded ``interrupted``; the worker exits rather than take the pool's next run."""
    if orphaned():
        os._exit(1)
    try:
        with worker_task():
            return execute(spec)
    except KeyboardInterrupt as interrupt:
        sys.stderr.flush()
        os._exit(exit_code(interrupt))
    finally:
        if orphaned():
            os._exit(1)


def _stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Withdraw the pool's queued runs and SIGTERM its workers (this process's only
    ``multiprocessing`` children): each running run records ``interrupted``, and every worker
    exits (:mod:`simpilco.interrupts`)."""
    pool.shutdown(wait=False, cancel_futures=True)
    for child in multiprocessing.active_children():
        child.terminate()


POOL_RETRIES = 2
"""How often a run whose worker pool broke (a worker segfaulted or was killed)
is started again in a new pool; it resumes from its run directory."""


def _result(future: cf.Future, spec: RunSpec) -> RunOutcome | None:
    """A worker's outcome; ``None`` when its pool broke; other failures are ``error``."""
    try:
        return future.result()
    except BrokenProcessPool:
        return None
    except Exception as exc:
        return RunOutcome(spec, "error", None, 0.0, f"worker process failed: {exc!r}")


def run_in_pools(
    todo: list[RunSpec],
    workers: int,
    outcomes: dict[str, RunOutcome],
    progress: Progress,
    echo: Callable[[str], None],
    poll_seconds: float,
    stall_seconds: float,
) -> None:
    """Run ``todo`` over ``workers`` spawned processes, with a new pool whenever one breaks.

    A segfault or kill of one worker (by :func:`kill_stalled` too) breaks
    the whole pool and fails every run still in it; those runs are started
    again (at most :data:`POOL_RETRIES` times each) and resume from what is
    on disk.
    """
    context = multiprocessing.get_context("spawn")
    retries = {spec.path: 0 for spec in todo}
    queue = list(todo)
    while queue:
        broken = []
        with cf.ProcessPoolExecutor(
            min(workers, len(queue)), mp_context=context, initializer=stop_with_parent
        ) as pool:
            pending = {pool.submit(_execute_in_worker, spec): spec for spec in queue}
            try:
                while pending:
                    raise_if_stopping()  # a Ctrl-C whose exception Python dropped
                    done, _ = cf.wait(pending, timeout=poll_seconds, return_when="FIRST_COMPLETED")
                    for future in done:
                        spec = pending.pop(future)
                        outcome = _result(future, spec)
                        if outcome is None and retries[spec.path] < POOL_RETRIES:
                            retries[spec.path] += 1
                            broken.append(spec)
                            continue
                        if outcome is None:
                            outcome = RunOutcome(
                                spec,
                                "error",
                                None,
                                0.0,
                                "its worker process pool broke "
                                f"{POOL_RETRIES + 1} times (a worker died)",
                            )
                        outcomes[spec.path] = outcome
                        progress.finished(outcome)
                    progress.poll(pending.values())
                    kill_stalled(pending.values(), progress.session, stall_seconds, echo)
            except KeyboardInterrupt:  # workers ignore Ctrl-C: only this process stops them
                _stop_workers(pool)
                raise  # leaving the pool's block waits for its workers to stop
        if broken:
            echo(
                f"{progress.stamp()} a worker process died; {len(broken)} run(s) start again "
                "in a new pool, resuming from their run directories"
            )
        queue = broken
