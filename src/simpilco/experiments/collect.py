"""The runs of a benchmark directory as the report reads them.

Everything comes from what the runs left on disk (each run directory, read
through :func:`simpilco.runs.read_run`, and the runner's status file beside
it), so the report can be regenerated at any time, also while a suite is
still running.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simpilco.experiments.suite import THESIS
from simpilco.runs import MetricsLine, RunDirectoryError, RunRecord, RunSummary, read_json, read_run

__all__ = ["RunData", "collect"]


@dataclass(frozen=True)
class RunData:
    """One run of a benchmark directory, with a summary.

    Attributes:
        record: its run directory, as read.
        summary: its ``summary.json``.
        status: the runner's record of it (``{}`` if none).
    """

    record: RunRecord
    summary: RunSummary
    status: Mapping[str, Any]

    @property
    def path(self) -> Path:
        """Its run directory."""
        return self.record.path

    @property
    def metrics(self) -> tuple[MetricsLine, ...]:
        """Its ``metrics.jsonl`` lines."""
        return self.record.metrics

    @property
    def learner(self) -> str:
        """The learner."""
        return self.summary.learner

    @property
    def system(self) -> str:
        """The system."""
        return self.summary.system

    @property
    def model_error(self) -> dict[str, float]:
        """The simplified model's wrong parameters (as its ``config.json`` records it)."""
        return self.record.model_error

    @property
    def complete(self) -> bool:
        """Done: success, its rollout budget spent or its wall-clock budget spent."""
        s = self.summary
        if s.success or s.rollouts >= s.max_rollouts:
            return True
        return self.status.get("state") == "wall_budget"

    @property
    def outcome(self) -> str:
        """How it ended, in words."""
        if self.summary.success:
            return "success"
        if self.status.get("state") == "error":
            return "error: " + self.status.get("message", "").splitlines()[0]
        if self.status.get("state") == "wall_budget":
            return "stopped at the wall-clock budget"
        if self.complete:
            return "rollout budget spent"
        return "in progress"

    def to_success(self) -> float:
        """Real rollouts to the first success; ``inf`` without one."""
        n = self.summary.rollouts_to_success
        return math.inf if n is None else float(n)

    def coverage(self) -> float | None:
        """Mean over its policy rollouts of the share of real states inside the predicted
        2-sigma band (``coverage_2sigma``; ``None`` where no line records it)."""
        values = [m.details.get("coverage_2sigma") for m in self.metrics]
        values = [v for v in values if v is not None]
        return sum(values) / len(values) if values else None

    def iterations(self) -> float:
        """Learning iterations to the first success; ``inf`` without one."""
        n = self.summary.learning_iterations
        return math.inf if n is None else float(n)


def collect(out: Path) -> list[RunData]:
    """Every readable run under ``out/runs`` that has a ``summary.json``, sorted by
    configuration (the thesis' first), learner and seed."""
    runs = []
    for summary_path in sorted((Path(out) / "runs").rglob("summary.json")):
        run_dir = summary_path.parent
        try:
            record = read_run(run_dir)
        except RunDirectoryError:
            continue
        if record.summary is None:
            continue
        status = read_json(run_dir.with_name(run_dir.name + ".json"))
        runs.append(RunData(record, record.summary, status if isinstance(status, dict) else {}))
    order = {name: i for i, name in enumerate(THESIS)}
    runs.sort(key=lambda r: (order.get(r.system, len(order)), r.system, r.learner, r.summary.seed))
    return runs
