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

import jax

from simpilco.learners.progress import Reporter

__all__ = ["COMPILE_EVENT", "CompileWatch"]

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
"""The :mod:`jax.monitoring` event of one XLA compilation."""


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
            self.reporter.compiling(str(kwargs.get("fun_name", "a program")))

    def _finished(self, event: str, seconds: float, **kwargs) -> None:
        if event == COMPILE_EVENT:
            self.reporter.compiled(str(kwargs.get("fun_name", "a program")), seconds)
