"""Learners: they own the loop, the data and the run directory.

``pilco`` is standard PILCO; ``difference`` is the thesis method (CMA-ES on
the simplified model, then a GP on the difference between the real
system and the simplified model's reference trajectory).
"""

from simpilco.learners.api import learn, open_run, plot, resume
from simpilco.learners.config import LEARNERS, LearnerConfig
from simpilco.learners.loop import LearningResult
from simpilco.runs import RunDirectory, RunDirectoryError

__all__ = [
    "LEARNERS",
    "LearnerConfig",
    "LearningResult",
    "RunDirectory",
    "RunDirectoryError",
    "learn",
    "open_run",
    "plot",
    "resume",
]
