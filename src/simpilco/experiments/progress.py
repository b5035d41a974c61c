"""Progress lines of a running suite: runs done of the total, and every change of a
running run's state (read from its status file and its ``metrics.jsonl``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from simpilco.experiments.settings import RunSpec
from simpilco.experiments.status import load_status
from simpilco.experiments.worker import RunOutcome
from simpilco.learners.strategies import strategy
from simpilco.runs import RunDirectoryError, read_run

__all__ = ["Progress", "describe"]


def describe(outcome: RunOutcome) -> str:
    """One run's outcome, in words."""
    s = outcome.summary
    if outcome.state == "error":
        return f"error: {outcome.message}"
    if s is None:
        return outcome.state
    result = (
        f"success after {s.rollouts_to_success} rollout(s)"
        if s.success
        else f"no success in {s.rollouts} rollout(s)"
    )
    stop = {"wall_budget": ", stopped at its wall-clock budget", "skipped": " (already done)"}
    return f"{result}, wall {s.wall_seconds:.0f} s{stop.get(outcome.state, '')}"


def _observe(spec: RunSpec) -> str:
    """A running run's state, from its ``metrics.jsonl``."""
    try:
        lines = read_run(spec.path).metrics
    except RunDirectoryError:
        lines = ()
    if not lines:
        return f"started: {strategy(spec.learner).first_stage}"
    last = lines[-1]
    return (
        f"{len(lines)}/{spec.max_rollouts} rollouts, last realised cost "
        f"{last.realised_cost:.2f}{' (success)' if last.success else ''}"
    )


class Progress:
    """Prints the progress lines of one invocation through ``echo``."""

    def __init__(self, total: int, done: int, echo: Callable[[str], None]):
        self.total, self.done, self.echo = total, done, echo
        self.seen: dict[str, str] = {}
        self.started = time.perf_counter()
        self.session = time.time()

    def stamp(self) -> str:
        """``[done/total done, seconds s]``."""
        return f"[{self.done}/{self.total} done, {time.perf_counter() - self.started:.0f} s]"

    def finished(self, outcome: RunOutcome) -> None:
        """A run is done: count it and say how it ended."""
        self.done += 1
        self.seen.pop(outcome.spec.path, None)
        self.echo(f"{self.stamp()} {outcome.spec.label}: {describe(outcome)}")

    def poll(self, running: Iterable[RunSpec]) -> None:
        """Say the state of every running run of this invocation that changed."""
        for spec in running:
            status = load_status(spec)
            if status.get("state") != "running" or status.get("session_started", 0) < self.session:
                continue  # queued, or left "running" by an earlier session that was killed
            state = _observe(spec)
            if self.seen.get(spec.path) != state:
                self.seen[spec.path] = state
                self.echo(f"{self.stamp()} {spec.label}: {state}")
