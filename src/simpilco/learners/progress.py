"""Progress shown on long work: iteration, stage, current J, elapsed time, compilation."""

from __future__ import annotations

import time
from collections.abc import Callable

from rich.console import Console

__all__ = ["Reporter"]


class Reporter:
    """Prints one line per event and a live status line for long stages.

    On a terminal a stage shows as a spinner with its latest detail; in a
    pipe or log file each stage start is a line of its own.

    Args:
        quiet: print nothing (tests, benchmarks).
        heartbeat: called on every event, printed or not (the benchmark
            runner's sign that a worker is still making progress).
    """

    def __init__(self, quiet: bool = False, heartbeat: Callable[[], None] | None = None):
        self.quiet = quiet
        self._heartbeat = heartbeat
        self.console = Console(stderr=True, highlight=False, log_path=False)
        self._status = None
        self._stage = ""
        self._started = time.perf_counter()
        self._detail = ""
        self._compiled: list[tuple[str, float]] = []

    def log(self, message: str) -> None:
        """A line that stays on screen."""
        self._beat()
        if not self.quiet:
            self.console.log(message)

    def begin(self, stage: str) -> None:
        """Start a stage: a spinner with its name until :meth:`end`."""
        self._beat()
        self._stage = stage
        self._started = time.perf_counter()
        self._compiled = []
        if self.quiet:
            return
        if self.console.is_terminal:
            self._status = self.console.status(stage)
            self._status.start()
        else:  # a log file or a pipe: one line per stage instead of a spinner
            self.console.log(stage + " ...")

    def update(self, detail: str) -> None:
        """Refresh the status line with e.g. the current J."""
        self._beat()
        self._detail = detail
        self._show(detail)

    def compiling(self, program: str) -> None:
        """A program starts compiling: the status line says so until the next update."""
        self._beat()
        self._show(f"compiling {program} (once per shape)")

    def compiled(self, program: str, seconds: float) -> None:
        """A program finished compiling in ``seconds``."""
        self._compiled.append((program, seconds))
        self._show(self._detail)

    def end(self) -> float:
        """Stop the spinner; returns the stage's seconds.

        A stage that compiled for a second or more logs what it compiled (JAX's
        compile event also covers a program read from the persistent cache).
        """
        self._beat()
        if self._status is not None:
            self._status.stop()
            self._status = None
        total = sum(s for _, s in self._compiled)
        if total >= 1.0 and not self.quiet:
            slowest = sorted(self._compiled, key=lambda c: -c[1])[:3]
            names = ", ".join(f"{name} {s:.1f} s" for name, s in slowest)
            self.console.log(
                f"{self._stage}: compiled or read from the cache {len(self._compiled)} "
                f"program(s) in {total:.1f} s ({names})"
            )
        self._compiled = []
        return time.perf_counter() - self._started

    def _show(self, detail: str) -> None:
        if self._status is not None:
            elapsed = time.perf_counter() - self._started
            self._status.update(f"{self._stage}: {detail} [{elapsed:.0f} s]")

    def _beat(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat()
