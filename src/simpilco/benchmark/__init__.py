"""The benchmark suite: the thesis' chapter 4 over seeds, and the report comparing it.

:mod:`~simpilco.benchmark.suite` defines the suites and holds the thesis'
numbers, :mod:`~simpilco.benchmark.runner` runs them (resumable, several
runs at once over processes) and :mod:`~simpilco.benchmark.report` writes
``results.csv``, ``report.md`` and its figures. The command line is
``simpilco benchmark`` and ``simpilco benchmark-report``.
"""

from simpilco.benchmark.report import write_report
from simpilco.benchmark.runner import BenchmarkSettings, RunOutcome, RunSpec, run_benchmark
from simpilco.benchmark.suite import SUITES, THESIS, Suite

__all__ = [
    "SUITES",
    "THESIS",
    "BenchmarkSettings",
    "RunOutcome",
    "RunSpec",
    "Suite",
    "run_benchmark",
    "write_report",
]
