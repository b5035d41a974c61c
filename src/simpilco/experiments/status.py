"""The runner's record of each run (``seed<k>.json`` beside its run directory), and
whether a run is new, half-finished or finished.

The record holds ``state`` (``running``, ``finished``, ``wall_budget``,
``error``, ``interrupted``), ``elapsed_seconds`` over every session of the run,
its budgets, the worker's ``pid``, ``session_started``, ``heartbeat`` and
``updated`` times, and an error ``message``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from simpilco.experiments.settings import RunSpec
from simpilco.runs import RunDirectoryError, RunSummary, is_run_directory, read_json, read_run

__all__ = ["load_status", "run_complete", "run_state", "write_json"]


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Replace ``path`` by the JSON of ``data`` (through a temporary file and a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def load_status(spec: RunSpec) -> dict[str, Any]:
    """The runner's record of a run (``{}`` if it has none)."""
    data = read_json(spec.status_path)
    return data if isinstance(data, dict) else {}


def run_complete(spec: RunSpec, summary: RunSummary | None, learner: Mapping[str, Any]) -> bool:
    """Success (and its ``confirm_rollouts`` after it), or the rollout budget spent;
    ``learner`` is the run's recorded learner configuration."""
    if summary is None:
        return False
    if summary.rollouts >= spec.max_rollouts:
        return True
    if not summary.success or summary.rollouts_to_success is None:
        return False
    confirm = int(learner.get("confirm_rollouts", 0))
    return summary.rollouts >= summary.rollouts_to_success + confirm


def run_state(spec: RunSpec) -> str:
    """``new``, ``partial`` (to be resumed) or ``finished`` (to be skipped).

    A run directory that cannot be read is ``partial``: resuming it reports why.
    """
    if not is_run_directory(spec.path):
        return "new"
    try:
        run = read_run(spec.path)
    except RunDirectoryError:
        return "partial"
    if run_complete(spec, run.summary, run.learner):
        return "finished"
    if load_status(spec).get("elapsed_seconds", 0.0) >= spec.wall_budget:
        return "finished"
    return "partial"
