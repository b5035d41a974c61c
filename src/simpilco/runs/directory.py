"""The run directory as the learners write it: every real rollout on disk the moment
it returns (see :mod:`simpilco.runs.layout` for the files).

:class:`RunDirectory` does not know the learner configuration's type: it
keeps whatever object it is given, writes its ``to_dict()`` into
``config.json`` and, on :meth:`RunDirectory.open`, rebuilds it with the
parser it is given (the learners pass ``LearnerConfig.from_dict``).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from simpilco.runs.files import atomic_write, npz_bytes, read_json_lines, to_json
from simpilco.runs.layout import (
    CONFIG,
    FORMAT,
    METRICS,
    SUBDIRECTORIES,
    SUMMARY,
    RunDirectoryError,
    read_arrays,
    read_config_document,
    read_rollouts,
    rollout_path,
    write_rollout,
)
from simpilco.runs.records import RolloutRecord

__all__ = ["LearnerDocument", "RunDirectory"]


class LearnerDocument(Protocol):
    """A learner configuration as a run directory records it."""

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain JSON data (``config.json``'s ``learner``)."""
        ...


ConfigT = TypeVar("ConfigT", bound=LearnerDocument)


class RunDirectory(Generic[ConfigT]):
    """Reads and writes one run directory.

    Attributes:
        path: the directory.
        config: the learner configuration (replaceable, e.g. a raised budget on resume).
        system_config: ``config.json``'s ``system`` document.
    """

    def __init__(self, path: Path, config: ConfigT, system_config: dict[str, Any]):
        self.path = Path(path)
        self.config = config
        self.system_config = system_config

    # ---- creation and opening -------------------------------------------------
    @classmethod
    def create(
        cls, path: str | os.PathLike, config: ConfigT, system_config: dict[str, Any]
    ) -> RunDirectory[ConfigT]:
        """Make a new run directory; an existing non-empty one is never touched."""
        path = Path(path)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise RunDirectoryError(
                f"{path} already exists and is not empty; choose another --out, "
                f"or continue it with `simpilco resume {path}`"
            )
        for sub in SUBDIRECTORIES:
            (path / sub).mkdir(parents=True, exist_ok=True)
        run = cls(path, config, system_config)
        document = {"format": FORMAT, "learner": config.to_dict(), "system": system_config}
        atomic_write(path / CONFIG, to_json(document).encode())
        return run

    @classmethod
    def open(
        cls,
        path: str | os.PathLike,
        parse_config: Callable[[dict[str, Any]], ConfigT],
    ) -> RunDirectory[ConfigT]:
        """Open an existing run directory for ``resume`` or ``plot``; ``parse_config``
        rebuilds the learner configuration from ``config.json``'s ``learner``."""
        path = Path(path)
        document = read_config_document(path)
        try:
            config = parse_config(document["learner"])
        except (KeyError, TypeError) as exc:
            raise RunDirectoryError(f"{path / CONFIG} is corrupt: missing {exc}") from None
        for sub in SUBDIRECTORIES:
            (path / sub).mkdir(exist_ok=True)
        return cls(path, config, document.get("system", {}))

    # ---- rollouts ----------------------------------------------------------------
    def rollout_path(self, index: int) -> Path:
        """Path of rollout ``index``."""
        return rollout_path(self.path, index)

    def save_rollout(self, record: RolloutRecord) -> Path:
        """Write one rollout (atomically) and return its path."""
        return write_rollout(self.path, record)

    def load_rollouts(self) -> list[RolloutRecord]:
        """All recorded rollouts, in order; a gap or a corrupt file is an error."""
        return read_rollouts(self.path)

    def load_checked_rollouts(self) -> list[RolloutRecord]:
        """:meth:`load_rollouts`, after reading ``reference.npz`` and every policy file the
        rollouts name: a damaged file is a :class:`RunDirectoryError` before anything
        that reads the run (``resume``, ``plot``) writes to it."""
        records = self.load_rollouts()
        self.load_arrays("reference.npz")
        for record in records:
            if record.policy_file:
                self.load_arrays(record.policy_file)
        return records

    # ---- policies and reference ----------------------------------------------------
    def save_arrays(self, relative: str, arrays: dict[str, Any]) -> Path:
        """Write a ``.npz`` of named arrays under the run directory (atomically)."""
        path = self.path / relative
        atomic_write(path, npz_bytes(arrays))
        return path

    def load_arrays(self, relative: str) -> dict[str, np.ndarray] | None:
        """Read a ``.npz`` written by :meth:`save_arrays`; ``None`` if absent."""
        path = self.path / relative
        if not path.is_file():
            return None
        return read_arrays(path, _remedy(relative))

    # ---- metrics and summary -----------------------------------------------------------
    def append_metrics(self, line: dict[str, Any]) -> None:
        """Append one JSON line to ``metrics.jsonl`` and sync it to disk."""
        with open(self.path / METRICS, "a") as f:
            f.write(to_json(line, indent=None) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def load_metrics(self) -> list[dict[str, Any]]:
        """Metric lines in order; a torn last line (crash while writing) is dropped."""
        return read_json_lines(self.path / METRICS)

    def rewrite_metrics(self, lines: list[dict[str, Any]]) -> None:
        """Replace ``metrics.jsonl`` with ``lines`` (drops a torn line on resume)."""
        text = "".join(to_json(line, indent=None) + "\n" for line in lines)
        atomic_write(self.path / METRICS, text.encode())

    def write_summary(self, summary: dict[str, Any]) -> None:
        """(Re)write ``summary.json``."""
        atomic_write(self.path / SUMMARY, to_json(summary).encode())

    def load_summary(self) -> dict[str, Any] | None:
        """``summary.json`` if present."""
        path = self.path / SUMMARY
        return json.loads(path.read_text()) if path.is_file() else None


def _remedy(relative: str) -> str:
    """What to do about the damaged run file ``relative``."""
    policy = re.fullmatch(r"policies/policy_(\d+)\.npz", relative)
    if policy is None:
        return "restore it from a copy: the run cannot continue without it"
    index = int(policy.group(1))
    return (
        f"restore it from a copy, or move it and every rollout from rollout_{index:03d}.npz on "
        f"out of the run directory to continue the run from rollout {index}"
    )
