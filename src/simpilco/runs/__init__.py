"""Runs: the one owner of the run directory's format.

The learners write a run through :class:`RunDirectory`; everything else
(the experiment suite, its report, the timing scripts) reads one through
:func:`read_run`, which gives typed records: :class:`RunSummary` for
``summary.json``, :class:`MetricsLine` for each line of ``metrics.jsonl``,
:class:`RolloutRecord` for each rollout. This package imports no learner:
the learner configuration is written through its ``to_dict()`` and read
back by the parser the learners give :meth:`RunDirectory.open`.
"""

from simpilco.runs.directory import LearnerDocument, RunDirectory
from simpilco.runs.files import read_json, to_json
from simpilco.runs.layout import RunDirectoryError
from simpilco.runs.reading import RunRecord, is_run_directory, read_run, run_directories
from simpilco.runs.records import MetricsLine, RolloutRecord, RunSummary

__all__ = [
    "LearnerDocument",
    "MetricsLine",
    "RolloutRecord",
    "RunDirectory",
    "RunDirectoryError",
    "RunRecord",
    "RunSummary",
    "is_run_directory",
    "read_json",
    "read_run",
    "run_directories",
    "to_json",
]
