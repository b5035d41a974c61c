"""The benchmark report: ``results.csv``, ``report.md`` and its figures.

It reads only what the runs left on disk (:func:`~simpilco.experiments.collect.collect`),
so it can be regenerated at any time, also while a suite is still running
(the report then says it is partial). It checks the targets it is given
(by default :data:`~simpilco.experiments.targets.TARGETS`) on every
configuration.

Statistics over seeds treat a run without success as needing infinitely
many rollouts (:mod:`~simpilco.experiments.statistics`). Wall time is the
whole run's, successful or not.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from simpilco.experiments.collect import RunData, collect
from simpilco.experiments.figures import learning_figure
from simpilco.experiments.markdown import (
    detail_table,
    failures,
    header,
    representative_section,
    targets_section,
    thesis_table,
)
from simpilco.experiments.suite import SUITES
from simpilco.experiments.targets import TARGETS, Target
from simpilco.runs import read_json

__all__ = ["write_csv", "write_report"]


def write_csv(path: Path, runs: list[RunData], out: Path) -> Path:
    """``results.csv``: one row per run, every ``summary.json`` field plus the runner's state."""
    columns = ["run_dir", "runner_state", "runner_elapsed_seconds", "outcome"]
    for run in runs:
        columns += [k for k in run.summary.to_json() if k not in columns]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for run in runs:
            row = {k: ("" if v is None else v) for k, v in run.summary.to_json().items()}
            row.update(
                run_dir=str(run.path.relative_to(out)),
                runner_state=run.status.get("state", ""),
                runner_elapsed_seconds=run.status.get("elapsed_seconds", ""),
                outcome=run.outcome,
            )
            writer.writerow(row)
    return path


def _planned(settings: dict[str, Any] | None) -> int | None:
    """Runs the directory's commands asked for: the distinct ``(learner, system, seed)`` of
    every command of ``benchmark.json`` (a directory can hold several, say 20 seeds of one
    learner and 5 of others), or ``None`` for an unknown suite."""
    if not settings or settings.get("suite") not in SUITES:
        return None
    commands = [i["settings"] for i in settings.get("invocations") or []] or [settings]
    suite = SUITES[settings["suite"]]
    return len(
        {
            (learner, system, seed)
            for command in commands
            for learner in command["learners"]
            for system in command.get("systems") or suite.systems
            for seed in range(command["seeds"])
        }
    )


def write_report(out: str | Path, targets: Sequence[Target] = TARGETS) -> list[Path]:
    """Write ``results.csv``, ``report.md`` and ``figures/*.png`` under ``out``, checking
    ``targets``; returns the files written."""
    out = Path(out)
    settings = read_json(out / "benchmark.json")
    settings = settings if isinstance(settings, dict) else None
    runs = collect(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written = [write_csv(out / "results.csv", runs, out)]
    finished = [r for r in runs if r.complete]
    sections: dict[str, dict[str, list[RunData]]] = {}
    for run in finished:
        sections.setdefault(run.system, {}).setdefault(run.learner, [])
        sections[run.system][run.learner].append(run)
    lines = header(settings, runs, _planned(settings)) + targets_section(sections, targets)
    for system, by_learner in sections.items():
        lines += [f"## {system}", "", *thesis_table(system, by_learner), ""]
        lines += [*detail_table(by_learner), ""]
        curve = learning_figure(system, by_learner, figures)
        written.append(curve)
        lines += [
            f"![learning curves, {system}](figures/{curve.name})",
            "",
            "Realised cost of each real rollout: median over seeds, band from the first to "
            "the third quartile; a run that stopped (at success or a budget) holds its last cost.",
            "",
        ]
        for learner, group in by_learner.items():
            lines += representative_section(system, learner, group, figures, written)
        unsuccessful = failures(by_learner)
        if unsuccessful:
            lines += ["Runs without success:", "", *unsuccessful, ""]
    notes = out / "notes.md"
    if notes.is_file():
        lines += [*notes_section(notes.read_text()), ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return [report, *written]


def notes_section(text: str) -> list[str]:
    """The report's closing section: ``notes.md`` as written, under a ``## Notes`` heading
    unless it opens with a section heading of its own."""
    text = text.strip()
    return [text] if text.startswith("## ") else ["## Notes", "", text]
