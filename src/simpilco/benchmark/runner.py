"""Running a benchmark suite: independent, resumable runs over processes.

Layout of a benchmark directory::

    BENCH/
      benchmark.json                        settings, machine, every command run on it
      runs/<learner>/<system>/seed<k>/      one run directory per run (``simpilco resume``-able)
      runs/<learner>/<system>/seed<k>.json  the runner's record of that run (state, seconds)
      results.csv, report.md, figures/      written by :mod:`simpilco.benchmark.report`

Each run is :func:`simpilco.learners.learn` (new) or
:func:`simpilco.learners.resume` (half-finished) in a worker process of
its own; a finished run (success, its rollout budget spent, or its
wall-clock budget spent) is skipped, so running the same command again
continues a suite where it stopped. The wall-clock budget is checked
between iterations (the loop's ``should_stop`` hook) and counts the
seconds of every session of the run. Workers are started with the
``spawn`` method: JAX is not fork-safe.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import platform
import shlex
import shutil
import signal
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from simpilco.benchmark.suite import Suite, get_suite, is_pendulum
from simpilco.errors import ConfigError
from simpilco.learners.api import learn, resume
from simpilco.learners.config import LEARNERS, LearnerConfig

__all__ = [
    "BenchmarkSettings",
    "RunOutcome",
    "RunSpec",
    "STALL_SECONDS",
    "execute",
    "kill_stalled",
    "machine_info",
    "run_benchmark",
    "run_state",
]

SETTINGS_FILE = "benchmark.json"


@dataclass(frozen=True)
class RunSpec:
    """One run of a suite.

    Attributes:
        learner: ``pilco`` or ``difference``.
        system: a named system.
        seed: the run's seed.
        max_rollouts: its budget of real rollouts.
        wall_budget: its wall-clock budget (s), over all its sessions.
        path: its run directory.
        options: further :class:`~simpilco.learners.config.LearnerConfig` fields.
        checked: the names among ``options`` given on the command line
            (``--learner-option``); a half-finished run made with other
            values for them is not resumed.
    """

    learner: str
    system: str
    seed: int
    max_rollouts: int
    wall_budget: float
    path: str
    options: dict[str, Any] = field(default_factory=dict)
    checked: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``learner system seed k``, for progress lines."""
        return f"{self.learner} {self.system} seed {self.seed}"

    @property
    def status_path(self) -> Path:
        """The runner's record of the run, beside its run directory."""
        return Path(self.path).with_name(Path(self.path).name + ".json")


def _integer_at_least(name: str, value: Any, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


@dataclass(frozen=True)
class BenchmarkSettings:
    """A validated benchmark invocation (suite, learners, seeds, budgets, output).

    Build it with :meth:`resolve`, which fills what is not given from the
    suite's defaults and checks every field (a bad one is a
    :class:`~simpilco.errors.ConfigError` naming the option and its range).
    """

    suite: str
    learners: tuple[str, ...]
    seeds: int
    systems: tuple[str, ...]
    out: Path
    workers: int
    max_rollouts_pendulum: int
    max_rollouts_cartpole: int
    wall_budget: float
    learner_options: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def resolve(
        cls,
        suite: str = "thesis",
        *,
        learners: Iterable[str] | str | None = None,
        seeds: int | None = None,
        systems: Iterable[str] | str | None = None,
        out: str | os.PathLike | None = None,
        workers: int | None = None,
        max_rollouts_pendulum: int | None = None,
        max_rollouts_cartpole: int | None = None,
        wall_budget: float | None = None,
        learner_options: Iterable[str] | dict[str, Any] | None = None,
    ) -> BenchmarkSettings:
        """Settings from the suite's defaults and the options given.

        ``learner_options`` are :class:`~simpilco.learners.config.LearnerConfig`
        fields given to every run (``NAME=VALUE`` strings, the value read as
        JSON where it parses, or a dict), on top of the suite's own.
        """
        spec = get_suite(suite)
        if learners is None:
            chosen = spec.learners
        else:
            if isinstance(learners, str):
                learners = learners.split(",")
            chosen = tuple(name.strip() for name in learners)
        if not chosen or any(name not in LEARNERS for name in chosen):
            raise ConfigError(
                f"--learners must be a comma-separated list of {', '.join(LEARNERS)}, "
                f"got {','.join(chosen)!r}"
            )
        if len(set(chosen)) != len(chosen):
            raise ConfigError(f"--learners names a learner twice: {','.join(chosen)!r}")
        if systems is None:
            subset = spec.systems
        else:
            if isinstance(systems, str):
                systems = systems.split(",")
            subset = tuple(name.strip() for name in systems)
        if not subset or any(name not in spec.systems for name in subset):
            raise ConfigError(
                f"--systems must be a comma-separated subset of the {spec.name} suite's "
                f"{', '.join(spec.systems)}, got {','.join(subset)!r}"
            )
        budget = spec.wall_budget if wall_budget is None else wall_budget
        if isinstance(budget, bool) or not isinstance(budget, int | float) or not budget > 0:
            raise ConfigError(f"--wall-budget must be a number of seconds > 0, got {budget!r}")
        return cls(
            suite=spec.name,
            learners=chosen,
            seeds=_integer_at_least("--seeds", spec.seeds if seeds is None else seeds, 1),
            systems=tuple(dict.fromkeys(subset)),
            out=Path(out) if out is not None else Path("bench") / spec.name,
            workers=_integer_at_least(
                "--workers", (os.cpu_count() or 1) if workers is None else workers, 1
            ),
            max_rollouts_pendulum=_integer_at_least(
                "--max-rollouts-pendulum",
                spec.max_rollouts_pendulum
                if max_rollouts_pendulum is None
                else max_rollouts_pendulum,
                2,
            ),
            max_rollouts_cartpole=_integer_at_least(
                "--max-rollouts-cartpole",
                spec.max_rollouts_cartpole
                if max_rollouts_cartpole is None
                else max_rollouts_cartpole,
                2,
            ),
            wall_budget=float(budget),
            learner_options=_learner_options(learner_options),
        )

    @property
    def suite_spec(self) -> Suite:
        """The :class:`~simpilco.benchmark.suite.Suite` of these settings."""
        return get_suite(self.suite)

    def command(self) -> str:
        """The full command line that reproduces these settings, every option explicit."""
        return "simpilco " + shlex.join(
            [
                "benchmark",
                "--suite",
                self.suite,
                "--learners",
                ",".join(self.learners),
                "--seeds",
                str(self.seeds),
                "--systems",
                ",".join(self.systems),
                "--out",
                str(self.out),
                "--workers",
                str(self.workers),
                "--max-rollouts-pendulum",
                str(self.max_rollouts_pendulum),
                "--max-rollouts-cartpole",
                str(self.max_rollouts_cartpole),
                "--wall-budget",
                f"{self.wall_budget:g}",
                *(
                    arg
                    for name, value in self.learner_options
                    for arg in ("--learner-option", f"{name}={json.dumps(value)}")
                ),
            ]
        )

    def runs(self) -> list[RunSpec]:
        """Every run, configuration by configuration, learner by learner, seed by seed."""
        suite = self.suite_spec
        options = {"plots": False, **suite.options, **dict(self.learner_options)}
        return [
            RunSpec(
                learner=learner,
                system=system,
                seed=seed,
                max_rollouts=self.max_rollouts_pendulum
                if is_pendulum(system)
                else self.max_rollouts_cartpole,
                wall_budget=self.wall_budget,
                path=str(self.out / "runs" / learner / system / f"seed{seed}"),
                options=options,
                checked=tuple(name for name, _ in self.learner_options),
            )
            for system in self.systems
            for learner in self.learners
            for seed in range(self.seeds)
        ]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (for ``benchmark.json``)."""
        data = asdict(self)
        data["learners"] = list(self.learners)
        data["systems"] = list(self.systems)
        data["out"] = str(self.out)
        data["learner_options"] = dict(self.learner_options)
        return data


_FIXED_BY_THE_RUNNER = ("learner", "system", "seed", "max_rollouts", "system_overrides", "plots")


def _learner_options(given: Iterable[str] | dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """Parse and check ``NAME=VALUE`` learner options (each a ConfigError if bad)."""
    if given is None:
        return ()
    if isinstance(given, dict):
        pairs = list(given.items())
    else:
        pairs = []
        for item in given:
            name, sep, text = item.partition("=")
            if not sep or not name.strip():
                raise ConfigError(f"--learner-option must be NAME=VALUE, got {item!r}")
            try:
                value = json.loads(text)
            except json.JSONDecodeError:
                value = text
            pairs.append((name.strip(), value))
    fields = set(LearnerConfig.__dataclass_fields__)
    for name, _ in pairs:
        if name not in fields or name in _FIXED_BY_THE_RUNNER:
            allowed = sorted(fields - set(_FIXED_BY_THE_RUNNER))
            raise ConfigError(
                f"--learner-option {name!r} is not a learner option the benchmark can set; "
                f"choose from {', '.join(allowed)}"
            )
    options = dict(pairs)
    LearnerConfig(**options)  # every value in its range, or a ConfigError naming it
    return tuple(sorted(options.items()))


# ---- one run ---------------------------------------------------------------------------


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
    summary: dict[str, Any] | None
    seconds: float
    message: str = ""


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def load_status(spec: RunSpec) -> dict[str, Any]:
    """The runner's record of a run (``{}`` if it has none)."""
    return _read_json(spec.status_path) or {}


def _summary_complete(spec: RunSpec, summary: dict[str, Any] | None) -> bool:
    """Success (and its confirmation rollouts), or the rollout budget spent."""
    if summary is None:
        return False
    if summary.get("rollouts", 0) >= spec.max_rollouts:
        return True
    if not summary.get("success"):
        return False
    config = _read_json(Path(spec.path) / "config.json") or {}
    confirm = int(config.get("learner", {}).get("confirm_rollouts", 0))
    return summary["rollouts"] >= summary["rollouts_to_success"] + confirm


def run_state(spec: RunSpec) -> str:
    """``new``, ``partial`` (to be resumed) or ``finished`` (to be skipped)."""
    path = Path(spec.path)
    if not (path / "config.json").is_file():
        return "new"
    summary = _read_json(path / "summary.json")
    if _summary_complete(spec, summary):
        return "finished"
    if load_status(spec).get("elapsed_seconds", 0.0) >= spec.wall_budget:
        return "finished"
    return "partial"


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


def execute(spec: RunSpec) -> RunOutcome:
    """Run, continue or skip one run (in a worker process); never raises on a failed run."""
    started = time.perf_counter()
    session = time.time()
    state = run_state(spec)
    path = Path(spec.path)
    if state == "finished":
        return RunOutcome(spec, "skipped", _read_json(path / "summary.json"), 0.0)
    if state == "partial":
        # A half-finished run continues with its own configuration; one made
        # with other options than these is not silently mixed into the results.
        stored = (_read_json(path / "config.json") or {}).get("learner", {})
        made = {name: stored.get(name, getattr(LearnerConfig(), name)) for name in spec.checked}
        differ = {
            name: (made[name], spec.options[name])
            for name in spec.checked
            if made[name] != spec.options[name]
        }
        if differ:
            message = "; ".join(
                f"{name} is {old!r} in the run, {new!r} in this benchmark"
                for name, (old, new) in differ.items()
            )
            return RunOutcome(spec, "error", None, 0.0, f"options differ: {message}")
    spent = float(load_status(spec).get("elapsed_seconds", 0.0))

    def elapsed() -> float:
        return spent + time.perf_counter() - started

    def should_stop() -> bool:
        record("running")  # keeps the seconds spent on disk should this process be killed
        return elapsed() >= spec.wall_budget

    last_beat = [time.time()]

    def heartbeat() -> None:  # the watchdog's sign of progress, at most every few seconds
        if time.time() - last_beat[0] >= _HEARTBEAT_SECONDS:
            record("running")

    def record(run_state: str, message: str = "") -> None:
        last_beat[0] = time.time()
        _write_json(
            spec.status_path,
            {
                "state": run_state,
                "elapsed_seconds": elapsed(),
                "wall_budget": spec.wall_budget,
                "max_rollouts": spec.max_rollouts,
                "message": message,
                "pid": os.getpid(),
                "session_started": session,
                "heartbeat": last_beat[0],
                "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            },
        )

    record("running")
    try:
        if state == "new":
            _clear_unstarted(path)
            result = learn(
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
            result = resume(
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
        return RunOutcome(
            spec, "error", _read_json(path / "summary.json"), elapsed() - spent, message
        )
    outcome = "finished" if _summary_complete(spec, result.summary) else "wall_budget"
    record(outcome)
    return RunOutcome(spec, outcome, result.summary, time.perf_counter() - started)


# ---- the suite -------------------------------------------------------------------------


def machine_info() -> dict[str, Any]:
    """The machine and software the runs ran on."""
    import jax
    import jaxlib
    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cache = os.environ.get("SIMPILCO_JAX_CACHE", "") or "~/.cache/simpilco/jax"
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": numpy.__version__,
        "jax_backend": jax.default_backend(),
        "jax_compilation_cache": cache,
    }


def _record_invocation(settings: BenchmarkSettings) -> None:
    path = settings.out / SETTINGS_FILE
    previous = _read_json(path) or {}
    invocations = previous.get("invocations", [])
    invocations.append(
        {
            "command": settings.command(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "settings": settings.to_dict(),
            "machine": machine_info(),
        }
    )
    _write_json(
        path,
        {"format": "simpilco-benchmark-1", **settings.to_dict(), "invocations": invocations},
    )


def _describe(outcome: RunOutcome) -> str:
    s = outcome.summary
    if outcome.state == "error":
        return f"error: {outcome.message}"
    if s is None:
        return outcome.state
    result = (
        f"success after {s['rollouts_to_success']} rollout(s)"
        if s["success"]
        else f"no success in {s['rollouts']} rollout(s)"
    )
    stop = {"wall_budget": ", stopped at its wall-clock budget", "skipped": " (already done)"}
    return f"{result}, wall {s['wall_seconds']:.0f} s{stop.get(outcome.state, '')}"


def _observe(spec: RunSpec) -> str:
    """A running run's state, from its ``metrics.jsonl``."""
    path = Path(spec.path) / "metrics.jsonl"
    lines = []
    try:
        for raw in path.read_text().splitlines():
            lines.append(json.loads(raw))
    except (OSError, json.JSONDecodeError):
        pass
    if not lines:
        return "started" if spec.learner == "pilco" else "CMA-ES on the simplified model"
    last = lines[-1]
    return (
        f"{len(lines)}/{spec.max_rollouts} rollouts, last realised cost "
        f"{last['realised_cost']:.2f}{' (success)' if last['success'] else ''}"
    )


class _Progress:
    """Progress lines: runs done of the total, and every change of a running run's state."""

    def __init__(self, total: int, done: int, echo: Callable[[str], None]):
        self.total, self.done, self.echo = total, done, echo
        self.seen: dict[str, str] = {}
        self.started = time.perf_counter()
        self.session = time.time()

    def stamp(self) -> str:
        return f"[{self.done}/{self.total} done, {time.perf_counter() - self.started:.0f} s]"

    def finished(self, outcome: RunOutcome) -> None:
        self.done += 1
        self.seen.pop(outcome.spec.path, None)
        self.echo(f"{self.stamp()} {outcome.spec.label}: {_describe(outcome)}")

    def poll(self, running: Iterable[RunSpec]) -> None:
        for spec in running:
            status = load_status(spec)
            if status.get("state") != "running" or status.get("session_started", 0) < self.session:
                continue  # queued, or left "running" by an earlier session that was killed
            state = _observe(spec)
            if self.seen.get(spec.path) != state:
                self.seen[spec.path] = state
                self.echo(f"{self.stamp()} {spec.label}: {state}")


_HEARTBEAT_SECONDS = 5.0
"""A worker writes its heartbeat to the run's status file at most this often."""

STALL_SECONDS = 1200.0
"""A worker whose run shows no progress event for this long is killed (its run
resumes in a new pool). Longer than any stage without events measured so far
(a cart-pole GP training, a few minutes); a worker once hung for 13 minutes
inside XLA with every thread waiting on a futex."""


def kill_stalled(
    running: Iterable[RunSpec], session: float, stall_seconds: float, echo: Callable[[str], None]
) -> list[RunSpec]:
    """SIGKILL the worker of every run of this session whose heartbeat is older than
    ``stall_seconds``; returns those runs. Killing breaks the pool, whose runs
    then resume from disk (:func:`_run_in_pools`)."""
    killed = []
    now = time.time()
    for spec in running:
        status = load_status(spec)
        if status.get("state") != "running" or status.get("session_started", 0) < session:
            continue
        beat = status.get("heartbeat", now)
        pid = status.get("pid")
        if now - beat <= stall_seconds or not isinstance(pid, int) or pid == os.getpid():
            continue
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            continue
        echo(
            f"{spec.label}: no progress for {now - beat:.0f} s (limit {stall_seconds:.0f} s); "
            f"killed its worker (pid {pid}), it resumes from its run directory"
        )
        killed.append(spec)
    return killed


_POOL_RETRIES = 2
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


def _run_in_pools(todo, workers, outcomes, progress, echo, poll_seconds, stall_seconds) -> None:
    """Run ``todo`` over ``workers`` spawned processes, with a new pool whenever one breaks.

    A segfault or kill of one worker (by :func:`kill_stalled` too) breaks
    the whole pool and fails every run still in it; those runs are started
    again (at most :data:`_POOL_RETRIES` times each) and resume from what is
    on disk.
    """
    context = multiprocessing.get_context("spawn")
    retries = {spec.path: 0 for spec in todo}
    queue = list(todo)
    while queue:
        broken = []
        with cf.ProcessPoolExecutor(min(workers, len(queue)), mp_context=context) as pool:
            pending = {pool.submit(execute, spec): spec for spec in queue}
            try:
                while pending:
                    done, _ = cf.wait(pending, timeout=poll_seconds, return_when="FIRST_COMPLETED")
                    for future in done:
                        spec = pending.pop(future)
                        outcome = _result(future, spec)
                        if outcome is None and retries[spec.path] < _POOL_RETRIES:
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
                                f"{_POOL_RETRIES + 1} times (a worker died)",
                            )
                        outcomes[spec.path] = outcome
                        progress.finished(outcome)
                    progress.poll(pending.values())
                    kill_stalled(pending.values(), progress.session, stall_seconds, echo)
            except KeyboardInterrupt:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        if broken:
            echo(
                f"{progress.stamp()} a worker process died; {len(broken)} run(s) start again "
                "in a new pool, resuming from their run directories"
            )
        queue = broken


def run_benchmark(
    settings: BenchmarkSettings,
    *,
    echo: Callable[[str], None] = print,
    poll_seconds: float = 5.0,
    stall_seconds: float = STALL_SECONDS,
) -> list[RunOutcome]:
    """Run every run of ``settings`` not finished yet, then write the report.

    With ``settings.workers == 1`` the runs run one after the other in this
    process; otherwise in that many ``spawn``-ed worker processes, watched
    for stalls (:func:`kill_stalled`, after ``stall_seconds``). Returns
    one :class:`RunOutcome` per run, in the order of
    :meth:`BenchmarkSettings.runs`.
    """
    from simpilco.benchmark.report import write_report

    settings.out.mkdir(parents=True, exist_ok=True)
    _record_invocation(settings)
    specs = settings.runs()
    states = [run_state(spec) for spec in specs]
    todo = [spec for spec, state in zip(specs, states, strict=True) if state != "finished"]
    echo(
        f"{settings.command()}\n{len(specs)} runs: {states.count('finished')} finished "
        f"(skipped), {states.count('partial')} to resume, {states.count('new')} new; "
        f"{min(settings.workers, max(1, len(todo)))} at a time"
    )
    progress = _Progress(len(specs), len(specs) - len(todo), echo)
    outcomes: dict[str, RunOutcome] = {}
    if settings.workers == 1:
        for spec in todo:
            echo(f"{progress.stamp()} {spec.label}: {run_state(spec)}, starting")
            outcomes[spec.path] = execute(spec)
            progress.finished(outcomes[spec.path])
    elif todo:
        _run_in_pools(todo, settings.workers, outcomes, progress, echo, poll_seconds, stall_seconds)
    for spec in specs:
        if spec.path not in outcomes:
            outcomes[spec.path] = RunOutcome(
                spec, "skipped", _read_json(Path(spec.path) / "summary.json"), 0.0
            )
    for path in write_report(settings.out):
        echo(f"wrote {path}")
    return [outcomes[spec.path] for spec in specs]
