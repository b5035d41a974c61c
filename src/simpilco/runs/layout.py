"""Where each file of a run directory is, and the files shared by writer and reader.

Layout::

    RUN/
      config.json              learner configuration, resolved system configuration
      reference.npz            difference method: reference trajectory and initial policy
      rollouts/rollout_000.npz observed states, applied controls, times, metadata
      policies/policy_001.npz  optimised policy parameters and the prediction made with them
      metrics.jsonl            one JSON line per real rollout (:class:`~simpilco.runs.MetricsLine`)
      summary.json             the run's result, rewritten after every rollout
                               (:class:`~simpilco.runs.RunSummary`)
      figures/                 per-iteration figures and the learning curve

``config.json`` is ``{"format": "simpilco-run-1", "learner": {...}, "system": {...}}``.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from simpilco.errors import SimpilcoError
from simpilco.runs.files import atomic_write, npz_bytes
from simpilco.runs.records import RolloutRecord

__all__ = [
    "CONFIG",
    "FORMAT",
    "METRICS",
    "SUBDIRECTORIES",
    "SUMMARY",
    "RunDirectoryError",
    "read_arrays",
    "read_config_document",
    "read_rollouts",
    "rollout_path",
    "write_rollout",
]

FORMAT = "simpilco-run-1"
"""The ``format`` of ``config.json``."""
CONFIG = "config.json"
METRICS = "metrics.jsonl"
SUMMARY = "summary.json"
SUBDIRECTORIES = ("rollouts", "policies", "figures")


class RunDirectoryError(SimpilcoError):
    """A run directory that cannot be created, or read back for ``resume``."""


_DAMAGED = (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error)
"""What ``np.load`` of a truncated, overwritten or foreign ``.npz`` raises."""


def read_arrays(file: Path, remedy: str) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` ``file``, read in full; a damaged file is a
    :class:`RunDirectoryError` naming it and saying what to do (``remedy``)."""
    try:
        with np.load(file, allow_pickle=False) as z:
            return {name: z[name] for name in z.files}
    except _DAMAGED as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise RunDirectoryError(f"{file} is damaged ({reason}); {remedy}") from None


def read_config_document(path: Path) -> dict[str, Any]:
    """``config.json`` of the run directory ``path``, checked to be one (its format)."""
    cfg = path / CONFIG
    if not path.is_dir():
        raise RunDirectoryError(f"{path} is not a directory")
    if not cfg.is_file():
        raise RunDirectoryError(f"{path} is not a simpilco run directory (no {CONFIG})")
    try:
        document = json.loads(cfg.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunDirectoryError(f"{cfg} is corrupt: {exc}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise RunDirectoryError(f"{cfg} is not a simpilco run configuration ({FORMAT})")
    return document


def rollout_path(path: Path, index: int) -> Path:
    """Path of rollout ``index`` of the run directory ``path``."""
    return path / "rollouts" / f"rollout_{index:03d}.npz"


def write_rollout(path: Path, record: RolloutRecord) -> Path:
    """Write one rollout into the run directory ``path`` (atomically); returns its file."""
    file = rollout_path(path, record.index)
    arrays = {
        "states": record.states,
        "controls": record.controls,
        "times": record.times,
        "kind": np.array(record.kind),
        "policy_file": np.array(record.policy_file),
        "failed": np.array(record.failed),
        "seed": np.array(record.seed),
    }
    atomic_write(file, npz_bytes(arrays))
    return file


def read_rollouts(path: Path) -> list[RolloutRecord]:
    """All rollouts of the run directory ``path``, in order; a gap or a corrupt file
    is a :class:`RunDirectoryError`."""
    records = []
    files = sorted((path / "rollouts").glob("rollout_*.npz"))
    for expected, file in enumerate(files):
        index = int(file.stem.split("_")[1])
        if index != expected:
            raise RunDirectoryError(f"rollout {expected} is missing from {file.parent}")
        z = read_arrays(
            file,
            f"restore it from a copy, or move it and every later rollout out of "
            f"{file.parent} to continue the run from rollout {index}",
        )
        try:
            records.append(
                RolloutRecord(
                    index,
                    z["states"],
                    z["controls"],
                    z["times"],
                    str(z["kind"]),
                    str(z["policy_file"]),
                    bool(z["failed"]),
                    int(z["seed"]),
                )
            )
        except KeyError as exc:
            raise RunDirectoryError(f"{file} is damaged: it lacks {exc}") from None
    return records
