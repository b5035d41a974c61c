"""Running a benchmark suite: independent, resumable runs, several at once.

Layout of a benchmark directory::

    BENCH/
      benchmark.json                        settings, machine, every command run on it
      runs/<learner>/<system>/seed<k>/      one run directory per run (``simpilco resume``-able)
      runs/<learner>/<system>/seed<k>.json  the runner's record of that run (state, seconds)
      results.csv, report.md, figures/      written by :mod:`simpilco.experiments.report`

Running the same command again continues a suite where it stopped: a
finished run is skipped, a half-finished one resumed
(:mod:`simpilco.experiments.worker`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from simpilco.experiments.machine import machine_info
from simpilco.experiments.progress import Progress
from simpilco.experiments.report import write_report
from simpilco.experiments.settings import BenchmarkSettings
from simpilco.experiments.status import run_state, write_json
from simpilco.experiments.supervision import STALL_SECONDS, run_in_pools
from simpilco.experiments.worker import RunOutcome, execute, read_summary
from simpilco.runs import read_json

__all__ = ["SETTINGS_FILE", "run_benchmark"]

SETTINGS_FILE = "benchmark.json"


def _record_invocation(settings: BenchmarkSettings) -> None:
    path = settings.out / SETTINGS_FILE
    previous = read_json(path)
    invocations = previous.get("invocations", []) if isinstance(previous, dict) else []
    invocations.append(
        {
            "command": settings.command(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "settings": settings.to_dict(),
            "machine": machine_info(),
        }
    )
    write_json(
        path,
        {"format": "simpilco-benchmark-1", **settings.to_dict(), "invocations": invocations},
    )


def run_benchmark(
    settings: BenchmarkSettings,
    *,
    echo: Callable[[str], None] = print,
    poll_seconds: float = 5.0,
    stall_seconds: float = STALL_SECONDS,
) -> list[RunOutcome]:
    """Run every run of ``settings`` not finished yet, then write the report.

    With ``settings.ray_address`` the runs are tasks on that Ray cluster
    (:mod:`~simpilco.experiments.ray_backend`). Else, with
    ``settings.workers == 1``, they run one after the other in this process;
    otherwise in that many ``spawn``-ed worker processes, watched for stalls
    (:func:`~simpilco.experiments.supervision.kill_stalled`, after
    ``stall_seconds``). Returns one :class:`RunOutcome` per run, in the order
    of :meth:`BenchmarkSettings.runs`.
    """
    settings.out.mkdir(parents=True, exist_ok=True)
    _record_invocation(settings)
    specs = settings.runs()
    states = [run_state(spec) for spec in specs]
    todo = [spec for spec, state in zip(specs, states, strict=True) if state != "finished"]
    at_once = (
        f"on the Ray cluster at {settings.ray_address}, {settings.ray_cpus:g} CPU(s) each"
        if settings.ray_address is not None
        else f"{min(settings.workers, max(1, len(todo)))} at a time"
    )
    echo(
        f"{settings.command()}\n{len(specs)} runs: {states.count('finished')} finished "
        f"(skipped), {states.count('partial')} to resume, {states.count('new')} new; {at_once}"
    )
    progress = Progress(len(specs), len(specs) - len(todo), echo)
    outcomes: dict[str, RunOutcome] = {}
    if settings.ray_address is not None and todo:
        from simpilco.experiments.ray_backend import run_on_ray

        run_on_ray(
            todo,
            settings.out,
            settings.ray_address,
            settings.ray_cpus,
            outcomes,
            progress,
            echo,
            poll_seconds,
            stall_seconds,
        )
    elif settings.workers == 1:
        for spec in todo:
            echo(f"{progress.stamp()} {spec.label}: {run_state(spec)}, starting")
            outcomes[spec.path] = execute(spec)
            progress.finished(outcomes[spec.path])
    elif todo:
        run_in_pools(todo, settings.workers, outcomes, progress, echo, poll_seconds, stall_seconds)
    for spec in specs:
        if spec.path not in outcomes:
            outcomes[spec.path] = RunOutcome(spec, "skipped", read_summary(Path(spec.path)), 0.0)
    for path in write_report(settings.out):
        echo(f"wrote {path}")
    return [outcomes[spec.path] for spec in specs]
