"""The record of one rollout on the real system."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from simpilco.errors import ConfigError

__all__ = ["Rollout"]


def _frozen(a, name: str, ndim: int) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.ndim != ndim:
        raise ConfigError(f"Rollout.{name} must have {ndim} dimension(s), got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Rollout:
    """What one run of the real system observed.

    Attributes:
        states: (H+1, D) observed states (true state plus measurement noise)
            at the start of each control period and at the end.
        controls: (H, F) controls actually applied (after clipping), each held
            over one period.
        times: (H+1,) times (s) of ``states``: ``0, dt, ..., H dt``.

    The arrays are read-only copies.
    """

    states: np.ndarray
    controls: np.ndarray
    times: np.ndarray

    def __post_init__(self) -> None:
        states = _frozen(self.states, "states", 2)
        controls = _frozen(self.controls, "controls", 2)
        times = _frozen(self.times, "times", 1)
        if not (len(states) == len(times) == len(controls) + 1):
            raise ConfigError(
                "Rollout needs H+1 states and times for H controls, got "
                f"{len(states)} states, {len(times)} times, {len(controls)} controls"
            )
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "controls", controls)
        object.__setattr__(self, "times", times)

    @property
    def horizon(self) -> int:
        """Number of control periods H."""
        return len(self.controls)

    def to_npz(self, path: str | os.PathLike) -> None:
        """Write the rollout to exactly ``path`` (NumPy ``.npz`` format)."""
        with open(path, "wb") as fh:
            np.savez(fh, states=self.states, controls=self.controls, times=self.times)

    @classmethod
    def from_npz(cls, path: str | os.PathLike) -> Rollout:
        """Read a rollout written by :meth:`to_npz`."""
        with np.load(path) as data:
            return cls(data["states"], data["controls"], data["times"])
