"""Errors that simpilco raises on purpose.

Every error here derives from :class:`SimpilcoError`, so a caller (the CLI in
particular) can tell a mistake in its input from a bug: the former is shown
as a one-line message, the latter as a traceback.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["ConfigError", "SimpilcoError", "UnknownSystemError"]


class SimpilcoError(Exception):
    """Base class of every deliberate simpilco error."""


class ConfigError(SimpilcoError, ValueError):
    """A configuration value or an input is out of its allowed range.

    The message names the field and the range it must lie in, for example
    ``"stiffness k must be >= 0, got -1.0"``.
    """


class UnknownSystemError(ConfigError):
    """A system name that is not one of the named configurations.

    Args:
        name: the name that was asked for.
        known: every name that would have been accepted.
    """

    def __init__(self, name: str, known: Iterable[str]):
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown system {name!r}; known systems: {', '.join(self.known)}")
