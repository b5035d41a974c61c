"""The programs JAX compiles during a run, shown on the progress line while they compile.

JAX announces each backend compilation through :mod:`jax.monitoring`: the
scalar event ``/jax/core/compile/backend_compile_duration`` (its start time)
when it begins, and a duration event of the same name when it ends. A
:class:`CompileWatch` passes both to the run's
:class:`~simpilco.learners.progress.Reporter`, which says "compiling ..." on
the status line and, at the end of a stage, how many programs it compiled
and in how long.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import jax

from simpilco.learners.progress import Reporter

__all__ = ["COMPILE_EVENT", "CompileWatch", "compilations"]

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
"""The :mod:`jax.monitoring` event of one XLA compilation."""


def _program(kwargs) -> str:
    return str(kwargs.get("fun_name", "a program"))


@contextmanager
def compilations() -> Iterator[list[tuple[str, float]]]:
    """While open, every compilation that finishes, as ``(program, seconds)`` in the list it
    yields (for counting them: benchmarks, and tests that a program is compiled only once)."""
    finished: list[tuple[str, float]] = []

    def listener(event: str, seconds: float, **kwargs) -> None:
        if event == COMPILE_EVENT:
            finished.append((_program(kwargs), seconds))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield finished
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


class CompileWatch:
    """A context manager: while it is open, every compilation is reported to ``reporter``."""

    def __init__(self, reporter: Reporter):
        self.reporter = reporter

    def __enter__(self) -> CompileWatch:
        jax.monitoring.register_scalar_listener(self._started)
        jax.monitoring.register_event_duration_secs_listener(self._finished)
        return self

    def __exit__(self, *exc) -> None:
        jax.monitoring.unregister_scalar_listener(self._started)
        jax.monitoring.unregister_event_duration_listener(self._finished)

    def _started(self, event: str, value: float, **kwargs) -> None:
        if event == COMPILE_EVENT:
            self.reporter.compiling(_program(kwargs))

    def _finished(self, event: str, seconds: float, **kwargs) -> None:
        if event == COMPILE_EVENT:
            self.reporter.compiled(_program(kwargs), seconds)
