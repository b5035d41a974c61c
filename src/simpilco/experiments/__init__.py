"""The experiment suite: the thesis' chapter 4 over seeds, and the report comparing it.

:mod:`~simpilco.experiments.suite` defines the suites and holds the thesis'
numbers, :mod:`~simpilco.experiments.targets` the acceptance targets the
report checks. :mod:`~simpilco.experiments.runner` runs a suite (resumable,
several runs at once over processes: :mod:`~simpilco.experiments.settings`,
:mod:`~simpilco.experiments.worker`, :mod:`~simpilco.experiments.supervision`,
:mod:`~simpilco.experiments.progress`) and :mod:`~simpilco.experiments.report`
writes ``results.csv``, ``report.md`` and its figures
(:mod:`~simpilco.experiments.collect`, :mod:`~simpilco.experiments.statistics`,
:mod:`~simpilco.experiments.figures`, :mod:`~simpilco.experiments.markdown`).
The command line is ``simpilco benchmark`` and ``simpilco benchmark-report``.
"""

from simpilco.experiments.report import write_report
from simpilco.experiments.runner import run_benchmark
from simpilco.experiments.settings import BenchmarkSettings, RunSpec
from simpilco.experiments.suite import SUITES, THESIS, Suite
from simpilco.experiments.targets import TARGETS, Target, TargetCheck
from simpilco.experiments.worker import RunOutcome

__all__ = [
    "SUITES",
    "TARGETS",
    "THESIS",
    "BenchmarkSettings",
    "RunOutcome",
    "RunSpec",
    "Suite",
    "Target",
    "TargetCheck",
    "run_benchmark",
    "write_report",
]
