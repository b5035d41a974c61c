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

The names below load on first use (PEP 562): the suites can be listed without
loading JAX.
"""

from simpilco._lazy import lazy_names

_HOMES = {
    "SUITES": "suite",
    "TARGETS": "targets",
    "THESIS": "suite",
    "BenchmarkSettings": "settings",
    "RunOutcome": "worker",
    "RunSpec": "settings",
    "Suite": "suite",
    "Target": "targets",
    "TargetCheck": "targets",
    "run_benchmark": "runner",
    "write_report": "report",
}
"""Each public name and the module of this package that defines it."""

__all__ = sorted(_HOMES)
__getattr__, __dir__ = lazy_names(__name__, _HOMES, globals())
