"""SIGTERM handled as Ctrl-C, so ``kill`` or a job scheduler stops a run as cleanly as a user.

Python's default for SIGTERM ends the process at once. For ``simpilco
benchmark`` that left its worker processes running without a parent: they
went on writing run directories that a second ``simpilco benchmark`` of the
same ``--out`` would then write too. Under :func:`sigterm_interrupts` a SIGTERM
raises :class:`Terminated`, a :class:`KeyboardInterrupt`, so every path that
handles Ctrl-C (record the run's state, stop the workers, print how to
continue) handles it too; the exit code tells the two apart (130, 143).

A pool's worker process (:func:`stop_with_parent`) is stopped by its
supervisor alone, with SIGTERM: it ignores SIGINT, so a Ctrl-C at the terminal,
which reaches every process of the terminal's group, cannot end one of its runs
while the pool hands it the next. Inside a task (:func:`worker_task`) the first
SIGTERM raises :class:`Terminated`; Python drops an exception raised in some
callbacks (a garbage-collection callback, ``__del__``), so the signal is also
remembered and :func:`raise_if_stopping`, called at the run's progress events,
raises it again. Between tasks a SIGTERM ends the worker at once. The worker
also stops by itself once the process that started it is gone, however it
ended: SIGKILL and the kernel's out-of-memory killer give it no chance to stop
its workers.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "Terminated",
    "exit_code",
    "orphaned",
    "raise_if_stopping",
    "sigterm_interrupts",
    "stop_with_parent",
    "worker_task",
]

_parent: int | None = None
"""The pid of the process that started this one, once :func:`stop_with_parent` has run."""

_in_task = False
"""Whether a worker process runs a task now (:func:`worker_task`)."""

_stopping = False
"""Whether a worker process has received SIGTERM."""


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM (under :func:`sigterm_interrupts` or
    :func:`stop_with_parent`)."""


def _terminated(signum, frame) -> None:
    raise Terminated()


def _worker_terminated(signum, frame) -> None:
    """A worker's SIGTERM: ends the process between tasks; within one, raises
    :class:`Terminated` the first time and is remembered for :func:`raise_if_stopping`."""
    global _stopping
    if not _in_task:
        os._exit(128 + signum)
    first, _stopping = not _stopping, True
    if first:
        raise Terminated()


def stop_with_parent(poll_seconds: float = 1.0) -> None:
    """A worker process's initialiser: from now on SIGINT is ignored, a SIGTERM stops it
    (:func:`_worker_terminated`), and a daemon thread sends it SIGTERM once its parent process
    is gone (the parent's pid, checked every ``poll_seconds``, is no longer its parent)."""
    global _parent
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_terminated)
    _parent = os.getppid()

    def watch() -> None:
        while not orphaned():
            time.sleep(poll_seconds)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="simpilco-parent-watch", daemon=True).start()


def orphaned() -> bool:
    """Whether :func:`stop_with_parent` ran in this process and its parent has gone since."""
    return _parent is not None and os.getppid() != _parent


@contextmanager
def worker_task() -> Iterator[None]:
    """Within the block the worker runs a task: a SIGTERM raises :class:`Terminated` instead
    of ending the process."""
    global _in_task
    _in_task = True
    try:
        yield
    finally:
        _in_task = False


def raise_if_stopping() -> None:
    """Raise :class:`Terminated` if this worker has received SIGTERM: the handler's own
    exception may have been dropped where it landed."""
    if _stopping:
        raise Terminated()


@contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Within the block a SIGTERM raises :class:`Terminated`; outside the main thread, where
    Python cannot install handlers, it changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def exit_code(interrupt: KeyboardInterrupt) -> int:
    """The shell's exit code of a process stopped by ``interrupt``: 143 for SIGTERM, else
    130 (SIGINT)."""
    return 128 + (signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT)
