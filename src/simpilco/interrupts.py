"""SIGTERM handled as Ctrl-C, so ``kill`` or a job scheduler stops a run as cleanly as a user.

Python's default for SIGTERM ends the process at once. For ``simpilco
benchmark`` that left its worker processes running without a parent: they
went on writing run directories that a second ``simpilco benchmark`` of the
same ``--out`` would then write too. Under :func:`sigterm_interrupts` a SIGTERM
raises :class:`Terminated`, a :class:`KeyboardInterrupt`, so every path that
handles Ctrl-C (record the run's state, stop the workers, print how to
continue) handles it too; the exit code tells the two apart (130, 143). A
pool's worker process (:func:`stop_with_parent`) also stops by itself once the
process that started it is gone, however it ended: SIGKILL and the kernel's
out-of-memory killer give it no chance to stop its workers.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Terminated", "exit_code", "orphaned", "sigterm_interrupts", "stop_with_parent"]

_parent: int | None = None
"""The pid of the process that started this one, once :func:`stop_with_parent` has run."""


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM (under :func:`sigterm_interrupts` or
    :func:`stop_with_parent`)."""


def _terminated(signum, frame) -> None:
    raise Terminated()


def stop_with_parent(poll_seconds: float = 1.0) -> None:
    """A worker process's initialiser: from now on a SIGTERM raises :class:`Terminated` in its
    main thread, and a daemon thread sends it SIGTERM once its parent process is gone (the
    parent's pid, checked every ``poll_seconds``, is no longer its parent)."""
    global _parent
    signal.signal(signal.SIGTERM, _terminated)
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
