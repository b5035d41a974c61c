"""A run directory read back, finished or still running, without writing to it.

:func:`read_run` is what the experiment suite and its report read a run
through; what older run directories lack is filled in here and nowhere
else (a run recorded before ``config.json`` kept its simplified model's
error takes the error its system's name has in
:data:`~simpilco.systems.registry.MODEL_ERRORS`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simpilco.runs.files import read_json, read_json_lines
from simpilco.runs.layout import (
    CONFIG,
    METRICS,
    SUMMARY,
    RunDirectoryError,
    read_config_document,
    read_rollouts,
)
from simpilco.runs.records import MetricsLine, RolloutRecord, RunSummary
from simpilco.systems.registry import MODEL_ERRORS

__all__ = ["RunRecord", "is_run_directory", "read_run", "run_directories"]


@dataclass(frozen=True)
class RunRecord:
    """A run directory as read at one moment.

    Attributes:
        path: the directory.
        learner: ``config.json``'s learner configuration, as plain data.
        system: ``config.json``'s system document (name, configuration, model error).
        summary: ``summary.json`` (``None`` before the first rollout).
        metrics: the lines of ``metrics.jsonl`` (a torn last line dropped).
    """

    path: Path
    learner: Mapping[str, Any]
    system: Mapping[str, Any]
    summary: RunSummary | None
    metrics: tuple[MetricsLine, ...]

    @property
    def model_error(self) -> dict[str, float]:
        """The simplified model's wrong parameters (name -> relative error)."""
        if "model_error" in self.system:
            return dict(self.system["model_error"])
        name = str(self.learner.get("system", ""))
        return dict(MODEL_ERRORS.get(name.split("(")[0], ()))

    def rollouts(self) -> list[RolloutRecord]:
        """Every recorded rollout, in order (read now, from disk)."""
        return read_rollouts(self.path)


def is_run_directory(path: str | os.PathLike) -> bool:
    """Whether ``path`` holds a run's ``config.json`` (the run has started)."""
    return (Path(path) / CONFIG).is_file()


def run_directories(root: str | os.PathLike) -> list[Path]:
    """Every run directory at or below ``root`` (a run's or a benchmark's directory), in
    order of their paths."""
    configs = Path(root).rglob(CONFIG)
    return sorted(config.parent for config in configs if is_run_directory(config.parent))


def read_run(path: str | os.PathLike) -> RunRecord:
    """Read the run directory ``path``; one that is not a run directory, or whose
    summary or metrics lack a field, is a :class:`RunDirectoryError`.

    A ``summary.json`` that is absent or not JSON reads as ``None``.
    """
    path = Path(path)
    document = read_config_document(path)
    learner = document.get("learner")
    if not isinstance(learner, dict):
        raise RunDirectoryError(f"{path / CONFIG} is corrupt: missing 'learner'")
    raw = read_json(path / SUMMARY)
    try:
        summary = None if raw is None else RunSummary.from_json(raw)
    except (KeyError, TypeError) as exc:
        raise RunDirectoryError(f"{path / SUMMARY} is corrupt: missing {exc}") from None
    metrics = []
    for number, line in enumerate(read_json_lines(path / METRICS), start=1):
        try:
            metrics.append(MetricsLine.from_json(line))
        except (KeyError, TypeError) as exc:
            raise RunDirectoryError(
                f"{path / METRICS} line {number} is corrupt: missing {exc}"
            ) from None
    return RunRecord(path, learner, document.get("system", {}), summary, tuple(metrics))
