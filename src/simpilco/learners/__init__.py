"""Learners: they own the loop, the data and the run directory.

``pilco`` is standard PILCO; ``difference`` is the thesis method (CMA-ES on
the simplified model, then a GP on the difference between the real system
and the simplified model's reference trajectory); ``residual`` trains the GP
on what a simplified model corrected by a fitted force gets wrong
(:mod:`simpilco.learners.strategies`).

The names below are imported on first use, so that reading the options
(:mod:`simpilco.learners.options`, :mod:`simpilco.learners.config`) loads
neither JAX nor matplotlib: ``simpilco learn --help`` answers at once.
"""

from importlib import import_module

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

_HOMES = {
    "LEARNERS": "simpilco.learners.options",
    "LearnerConfig": "simpilco.learners.config",
    "LearningResult": "simpilco.learners.loop",
    "RunDirectory": "simpilco.runs",
    "RunDirectoryError": "simpilco.runs",
    "learn": "simpilco.learners.api",
    "open_run": "simpilco.learners.api",
    "plot": "simpilco.learners.api",
    "resume": "simpilco.learners.api",
}


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'simpilco.learners' has no attribute {name!r}")
    return getattr(import_module(_HOMES[name]), name)


def __dir__() -> list[str]:
    return sorted(__all__)
