"""The run directory: every real rollout on disk the moment it returns.

Layout::

    RUN/
      config.json              learner configuration, resolved system configuration
      reference.npz            difference method: reference trajectory and initial policy
      rollouts/rollout_000.npz observed states, applied controls, times, metadata
      policies/policy_001.npz  optimised policy parameters and the prediction made with them
      metrics.jsonl            one JSON line per real rollout
      summary.json             the run's result (rewritten after every rollout)
      figures/                 per-iteration figures and the learning curve

Every file is written to a temporary name, flushed to disk and renamed,
so a crash or ``SIGKILL`` leaves either the old file or the new one, never
a torn one. ``metrics.jsonl`` is appended and synced line by line; a torn
last line is ignored when the run is read back.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from simpilco.errors import SimpilcoError
from simpilco.learners.config import LearnerConfig

__all__ = ["RunDirectoryError", "RunDirectory", "RolloutRecord"]

_FORMAT = "simpilco-run-1"


class RunDirectoryError(SimpilcoError):
    """A run directory that cannot be created, or read back for ``resume``."""


@dataclasses.dataclass(frozen=True)
class RolloutRecord:
    """A real rollout as recorded.

    Attributes:
        index: position in the run (0-based).
        states: ``(H + 1, D)`` observed states.
        controls: ``(H, F)`` applied controls.
        times: ``(H + 1,)`` times (s).
        kind: ``"random"`` (random controls), ``"initial"`` (the CMA-ES policy)
            or ``"policy"`` (an optimised policy).
        policy_file: name of the policy file that produced it ("" for random).
        failed: the rollout left its physical bounds or is not finite; it is
            kept on disk but not used for training.
        seed: the seed the real system was run with.
    """

    index: int
    states: np.ndarray
    controls: np.ndarray
    times: np.ndarray
    kind: str
    policy_file: str
    failed: bool
    seed: int

    def to_rollout(self):
        """The observed data as a :class:`simpilco.systems.Rollout` (for the success test)."""
        from simpilco.systems import Rollout

        return Rollout(self.states, self.controls, self.times)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _npz_bytes(arrays: dict[str, Any]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(obj: Any, indent: int | None = 2) -> str:
    """JSON text of plain data, NumPy arrays and scalars included."""
    return json.dumps(obj, indent=indent, default=_json_default, allow_nan=True)


class RunDirectory:
    """Reads and writes one run directory (see the module docstring)."""

    def __init__(self, path: Path, config: LearnerConfig, system_config: dict[str, Any]):
        self.path = Path(path)
        self.config = config
        self.system_config = system_config

    # ---- creation and opening -------------------------------------------------
    @classmethod
    def create(
        cls, path: str | os.PathLike, config: LearnerConfig, system_config: dict[str, Any]
    ) -> RunDirectory:
        """Make a new run directory; an existing non-empty one is never touched."""
        path = Path(path)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise RunDirectoryError(
                f"{path} already exists and is not empty; choose another --out, "
                f"or continue it with `simpilco resume {path}`"
            )
        for sub in ("rollouts", "policies", "figures"):
            (path / sub).mkdir(parents=True, exist_ok=True)
        run = cls(path, config, system_config)
        document = {
            "format": _FORMAT,
            "learner": config.to_dict(),
            "system": system_config,
        }
        _atomic_write(path / "config.json", to_json(document).encode())
        return run

    @classmethod
    def open(cls, path: str | os.PathLike) -> RunDirectory:
        """Open an existing run directory for ``resume`` or ``plot``."""
        path = Path(path)
        cfg = path / "config.json"
        if not path.is_dir():
            raise RunDirectoryError(f"{path} is not a directory")
        if not cfg.is_file():
            raise RunDirectoryError(f"{path} is not a simpilco run directory (no config.json)")
        try:
            document = json.loads(cfg.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RunDirectoryError(f"{cfg} is corrupt: {exc}") from None
        if not isinstance(document, dict) or document.get("format") != _FORMAT:
            raise RunDirectoryError(f"{cfg} is not a simpilco run configuration ({_FORMAT})")
        try:
            config = LearnerConfig.from_dict(document["learner"])
        except (KeyError, TypeError) as exc:
            raise RunDirectoryError(f"{cfg} is corrupt: missing {exc}") from None
        for sub in ("rollouts", "policies", "figures"):
            (path / sub).mkdir(exist_ok=True)
        return cls(path, config, document.get("system", {}))

    # ---- rollouts ----------------------------------------------------------------
    def rollout_path(self, index: int) -> Path:
        """Path of rollout ``index``."""
        return self.path / "rollouts" / f"rollout_{index:03d}.npz"

    def save_rollout(self, record: RolloutRecord) -> Path:
        """Write one rollout (atomically) and return its path."""
        path = self.rollout_path(record.index)
        arrays = {
            "states": record.states,
            "controls": record.controls,
            "times": record.times,
            "kind": np.array(record.kind),
            "policy_file": np.array(record.policy_file),
            "failed": np.array(record.failed),
            "seed": np.array(record.seed),
        }
        _atomic_write(path, _npz_bytes(arrays))
        return path

    def load_rollouts(self) -> list[RolloutRecord]:
        """All recorded rollouts, in order; a gap or a corrupt file is an error."""
        records = []
        files = sorted((self.path / "rollouts").glob("rollout_*.npz"))
        for expected, file in enumerate(files):
            index = int(file.stem.split("_")[1])
            if index != expected:
                raise RunDirectoryError(f"rollout {expected} is missing from {file.parent}")
            try:
                with np.load(file) as z:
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
            except (OSError, KeyError, ValueError) as exc:
                raise RunDirectoryError(f"{file} is corrupt: {exc}") from None
        return records

    # ---- policies and reference ----------------------------------------------------
    def save_arrays(self, relative: str, arrays: dict[str, Any]) -> Path:
        """Write a ``.npz`` of named arrays under the run directory (atomically)."""
        path = self.path / relative
        _atomic_write(path, _npz_bytes(arrays))
        return path

    def load_arrays(self, relative: str) -> dict[str, np.ndarray] | None:
        """Read a ``.npz`` written by :meth:`save_arrays`; ``None`` if absent."""
        path = self.path / relative
        if not path.is_file():
            return None
        try:
            with np.load(path) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise RunDirectoryError(f"{path} is corrupt: {exc}") from None

    # ---- metrics and summary -----------------------------------------------------------
    def append_metrics(self, line: dict[str, Any]) -> None:
        """Append one JSON line to ``metrics.jsonl`` and sync it to disk."""
        with open(self.path / "metrics.jsonl", "a") as f:
            f.write(to_json(line, indent=None) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def load_metrics(self) -> list[dict[str, Any]]:
        """Metric lines in order; a torn last line (crash while writing) is dropped."""
        path = self.path / "metrics.jsonl"
        if not path.is_file():
            return []
        lines = []
        for raw in path.read_text().splitlines():
            try:
                lines.append(json.loads(raw))
            except json.JSONDecodeError:
                break
        return lines

    def rewrite_metrics(self, lines: list[dict[str, Any]]) -> None:
        """Replace ``metrics.jsonl`` with ``lines`` (drops a torn line on resume)."""
        text = "".join(to_json(line, indent=None) + "\n" for line in lines)
        _atomic_write(self.path / "metrics.jsonl", text.encode())

    def write_summary(self, summary: dict[str, Any]) -> None:
        """(Re)write ``summary.json``."""
        _atomic_write(self.path / "summary.json", to_json(summary).encode())

    def load_summary(self) -> dict[str, Any] | None:
        """``summary.json`` if present."""
        path = self.path / "summary.json"
        return json.loads(path.read_text()) if path.is_file() else None
