"""One run of a suite, as a worker process runs it: new, resumed or skipped.

Each run is :func:`simpilco.learners.learn` (new) or
:func:`simpilco.learners.resume` (half-finished); a finished run (success,
its rollout budget spent, or its wall-clock budget spent) is skipped. The
wall-clock budget is checked between iterations (the loop's
``should_stop`` hook) and counts the seconds of every session of the run;
the learner's progress events refresh the run's heartbeat for the watchdog
(:mod:`simpilco.experiments.supervision`) and raise a signal to stop again
should its first exception have been dropped
(:func:`simpilco.interrupts.raise_if_stopping`).
"""

from __future__ import annotations

import os
import shutil
import socket
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from simpilco.errors import ConfigError
from simpilco.experiments.settings import RunSpec
from simpilco.experiments.status import load_status, run_complete, run_state, write_json
from simpilco.interrupts import raise_if_stopping
from simpilco.learners.api import learn, resume
from simpilco.learners.config import option_specs
from simpilco.runs import RunDirectoryError, RunRecord, RunSummary, read_run

__all__ = ["HEARTBEAT_SECONDS", "RunOutcome", "execute", "read_summary"]

HEARTBEAT_SECONDS = 5.0
"""A worker writes its heartbeat to the run's status file at most this often."""


@dataclass(frozen=True)
class RunOutcome:
    """What one call of :func:`execute` did.

    Attributes:
        spec: the run.
        state: ``skipped`` (it was finished already), ``finished`` (success or
            rollout budget spent), ``wall_budget`` (stopped at its wall-clock
            budget) or ``error``.
        summary: its ``summary.json`` (``None`` if it has none).
        seconds: seconds this call took.
        message: the error, for ``error``.
    """

    spec: RunSpec
    state: str
    summary: RunSummary | None
    seconds: float
    message: str = ""


def _read(path: Path) -> RunRecord | None:
    """The run directory, ``None`` where it cannot be read."""
    try:
        return read_run(path)
    except RunDirectoryError:
        return None


def read_summary(path: Path) -> RunSummary | None:
    """The run's summary, ``None`` where it has none or cannot be read."""
    run = _read(path)
    return None if run is None else run.summary


def _clear_unstarted(path: Path) -> None:
    """Remove a run directory a crash left without its configuration (no file in it)."""
    if not path.exists():
        return
    if any(p.is_file() for p in path.rglob("*")):
        raise ConfigError(
            f"{path} holds files but no config.json; it is not a run directory, "
            f"move it away before running the benchmark"
        )
    shutil.rmtree(path)


def _options_differ(spec: RunSpec) -> str:
    """How the half-finished run's options checked by ``spec`` differ from the
    benchmark's ("" where they agree): such a run is not silently mixed into the
    results."""
    run = _read(Path(spec.path))
    stored = {} if run is None else run.learner
    defaults = {option.name: option.default for option in option_specs()}
    made = {name: stored.get(name, defaults[name]) for name in spec.checked}
    return "; ".join(
        f"{name} is {made[name]!r} in the run, {spec.options[name]!r} in this benchmark"
        for name in spec.checked
        if made[name] != spec.options[name]
    )


def _free_compiled_programs() -> None:
    """Drop the compiled programs JAX holds in this process (``jax.clear_caches``).

    A process that runs one run after another (``--workers 1``, a pool's or
    Ray's worker) would keep every run's programs: a user's system is a new
    object in each run, so each run compiles (or reads from the persistent
    cache) its own. A process of the ``user`` suite held 25 000 memory maps
    after five ``mountain-car`` runs and failed in its seventh run, at the
    kernel's limit of 65 530 (LLVM: "Cannot allocate memory"). The next run
    reads its programs back from the persistent cache.
    """
    import jax

    jax.clear_caches()


def execute(spec: RunSpec) -> RunOutcome:
    """Run, continue or skip one run (in a worker process); never raises on a failed run."""
    started = time.perf_counter()
    session = time.time()
    state = run_state(spec)
    path = Path(spec.path)
    if state == "finished":
        return RunOutcome(spec, "skipped", read_summary(path), 0.0)
    if state == "partial":
        differ = _options_differ(spec)
        if differ:
            return RunOutcome(spec, "error", None, 0.0, f"options differ: {differ}")
    spent = float(load_status(spec).get("elapsed_seconds", 0.0))

    def elapsed() -> float:
        return spent + time.perf_counter() - started

    def should_stop() -> bool:
        raise_if_stopping()
        record("running")  # keeps the seconds spent on disk should this process be killed
        return elapsed() >= spec.wall_budget

    last_beat = [time.time()]

    def heartbeat() -> None:  # the watchdog's sign of progress, at most every few seconds
        raise_if_stopping()
        if time.time() - last_beat[0] >= HEARTBEAT_SECONDS:
            record("running")

    def record(run_state: str, message: str = "") -> None:
        last_beat[0] = time.time()
        write_json(
            spec.status_path,
            {
                "state": run_state,
                "elapsed_seconds": elapsed(),
                "wall_budget": spec.wall_budget,
                "max_rollouts": spec.max_rollouts,
                "message": message,
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "session_started": session,
                "heartbeat": last_beat[0],
                "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            },
        )

    record("running")
    try:
        if state == "new":
            _clear_unstarted(path)
            learn(
                spec.system,
                spec.learner,
                spec.seed,
                path,
                quiet=True,
                should_stop=should_stop,
                heartbeat=heartbeat,
                max_rollouts=spec.max_rollouts,
                **spec.options,
            )
        else:
            resume(
                path,
                quiet=True,
                should_stop=should_stop,
                heartbeat=heartbeat,
                max_rollouts=spec.max_rollouts,
            )
    except KeyboardInterrupt:
        record("interrupted")
        raise
    except Exception as exc:  # a failed run is reported, the suite goes on
        message = f"{type(exc).__name__}: {exc}"
        record("error", message + "\n" + traceback.format_exc(limit=8))
        return RunOutcome(spec, "error", read_summary(path), elapsed() - spent, message)
    finally:
        _free_compiled_programs()
    run = _read(path)
    summary = None if run is None else run.summary
    finished = run is not None and run_complete(spec, summary, run.learner)
    record("finished" if finished else "wall_budget")
    return RunOutcome(
        spec, "finished" if finished else "wall_budget", summary, time.perf_counter() - started
    )
