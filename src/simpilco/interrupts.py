"""SIGINT and SIGTERM as interrupts that are not lost, so Ctrl-C, ``kill`` or a job scheduler
stops a run cleanly.

Python's default for SIGTERM ends the process at once. For ``simpilco
benchmark`` that left its worker processes running without a parent: they
went on writing run directories that a second ``simpilco benchmark`` of the
same ``--out`` would then write too. Under :func:`interrupt_signals` a SIGTERM
raises :class:`Terminated`, a :class:`KeyboardInterrupt`, so every path that
handles Ctrl-C (record the run's state, stop the workers, print how to
continue) handles it too; the exit code tells the two apart (130, 143).

Python drops an exception raised in some callbacks (a garbage-collection
callback such as JAX's, ``__del__``), printing "Exception ignored": a Ctrl-C
that lands there would be lost. A signal that lands in one is sent again a
moment later; and the first signal is remembered, so :func:`raise_if_stopping`,
called where a long job polls (the benchmark's supervising loop, a run's
progress events), raises it again should it have been dropped anyway.

A pool's worker process (:func:`stop_with_parent`) is stopped by its
supervisor alone, with SIGTERM: it ignores SIGINT, so a Ctrl-C at the terminal,
which reaches every process of the terminal's group, cannot end one of its runs
while the pool hands it the next. Inside a task (:func:`worker_task`) a SIGTERM
raises :class:`Terminated` once; between tasks it ends the worker at once.
The worker also stops by itself once the process that started it is gone,
however it ended: SIGKILL and the kernel's out-of-memory killer give it no
chance to stop its workers.
"""

from __future__ import annotations

import gc
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = [
    "Terminated",
    "exit_code",
    "interrupt_signals",
    "orphaned",
    "raise_if_stopping",
    "stop_with_parent",
    "worker_task",
]

_parent: int | None = None
"""The pid of the process that started this one, once :func:`stop_with_parent` has run."""

_in_task = False
"""Whether a worker process runs a task now (:func:`worker_task`)."""


@dataclass
class _Stop:
    """What this process knows of the signal that stops it.

    Attributes:
        signum: the first SIGINT or SIGTERM a handler of this module took.
        raised: whether its interrupt has been raised (by the handler or
            :func:`raise_if_stopping`); a later signal does not interrupt the clean-up.
    """

    signum: int | None = None
    raised: bool = False


_stop = _Stop()


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM (under :func:`interrupt_signals` or
    :func:`stop_with_parent`)."""


def _interrupt(signum: int) -> KeyboardInterrupt:
    """The exception that stands for signal ``signum``."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


REDELIVER_SECONDS = 0.05
"""A signal that lands where its exception would be dropped is sent again after this long."""


def _lands_where_dropped(frame) -> bool:
    """Whether an exception raised in ``frame`` would be dropped: it, or a frame that called
    it, runs a garbage-collection callback or a ``__del__`` method, whose exceptions Python
    prints ("Exception ignored in") and discards."""
    callbacks = {getattr(callback, "__code__", None) for callback in gc.callbacks}
    while frame is not None:
        if frame.f_code in callbacks or frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def _deliver_later(signum: int) -> None:
    """Send ``signum`` to this process again after :data:`REDELIVER_SECONDS`, unless its
    interrupt has been raised by then or the block that took it has ended."""
    stop = _stop

    def deliver() -> None:
        if stop is _stop and not stop.raised:
            os.kill(os.getpid(), signum)

    timer = threading.Timer(REDELIVER_SECONDS, deliver)
    timer.daemon = True
    timer.start()


def _take(signum, frame) -> None:
    """Remember the signal, and raise its interrupt once, where it will not be dropped."""
    if _stop.signum is None:
        _stop.signum = signum
    if _stop.raised:
        return
    if _lands_where_dropped(frame):
        _deliver_later(signum)
        return
    _stop.raised = True
    raise _interrupt(signum)


def _worker_terminated(signum, frame) -> None:
    """A worker's SIGTERM: ends the process between tasks, is taken as a command's within
    one (:func:`_take`)."""
    if not _in_task:
        os._exit(128 + signum)
    _take(signum, frame)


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
    """Raise the interrupt of a signal this process took earlier (:class:`Terminated` for
    SIGTERM, else :class:`KeyboardInterrupt`), should the handler's own exception have been
    dropped where it landed."""
    if _stop.signum is not None:
        _stop.raised = True
        raise _interrupt(_stop.signum)


@contextmanager
def interrupt_signals() -> Iterator[None]:
    """Within the block a SIGTERM raises :class:`Terminated` and a SIGINT
    :class:`KeyboardInterrupt` (unless this process ignores SIGINT, as a background job
    does), once, each remembered for :func:`raise_if_stopping` until the block ends. Outside
    the main thread, where Python cannot install handlers, it changes nothing."""
    global _stop
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _take)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _take)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _stop = _Stop()


def exit_code(interrupt: KeyboardInterrupt) -> int:
    """The shell's exit code of a process stopped by ``interrupt``: 143 for SIGTERM, else
    130 (SIGINT)."""
    return 128 + (signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT)
