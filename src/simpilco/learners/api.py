"""The Python API mirroring the CLI: ``learn``, ``resume``, ``plot``."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from simpilco.learners.cache import enable_compilation_cache
from simpilco.learners.config import LearnerConfig
from simpilco.learners.loop import LearningResult, resolve_defaults, run_learning
from simpilco.learners.progress import Reporter
from simpilco.runs import RunDirectory, RunDirectoryError, to_json
from simpilco.systems import LearningSystem, get_system

__all__ = ["learn", "open_run", "plot", "resume"]


def _system_document(system: LearningSystem) -> dict[str, Any]:
    """The system as ``config.json`` records it: name, configuration and model error."""
    return {
        "name": system.name,
        "config": dataclasses.asdict(system.config),
        "model_error": dict(system.model_error),
    }


def _check_same_system(run: RunDirectory, plant: LearningSystem) -> None:
    """``resume`` must continue with the system the run was made with.

    A named system is rebuilt from its name and overrides; if this version
    of simpilco defines it differently (its configuration or its simplified
    model's error), the recorded rollouts and the new ones would come from
    different systems. Runs recorded before ``model_error`` was kept are
    checked on their configuration only.
    """
    stored = run.system_config
    current = json.loads(to_json(_system_document(plant)))
    for key in ("config", "model_error"):
        if key in stored and stored[key] != current[key]:
            raise RunDirectoryError(
                f"{run.path}: system {current['name']!r} has {key} {current[key]} in this "
                f"version of simpilco but the run was made with {stored[key]}; resuming "
                "would mix two systems (start a new run instead)"
            )


def open_run(path: str | os.PathLike) -> RunDirectory:
    """An existing run directory, its configuration read as a :class:`LearnerConfig`."""
    return RunDirectory.open(path, LearnerConfig.from_dict)


def learn(
    system: str = "pendulum-spring/k100",
    learner: str = "difference",
    seed: int = 0,
    out: str | os.PathLike | None = None,
    *,
    quiet: bool = False,
    system_overrides: dict[str, Any] | None = None,
    should_stop: Callable[[], bool] | None = None,
    heartbeat: Callable[[], None] | None = None,
    **options: Any,
) -> LearningResult:
    """Learn a controller for a system's real version.

    Args:
        system: a named system (see ``simpilco systems``).
        learner: ``"pilco"``, ``"difference"`` (the thesis method) or ``"residual"``.
        seed: seed of every random choice.
        out: run directory (must not exist or be empty); default
            ``runs/<learner>-<system>-seed<seed>-<time>``.
        quiet: print no progress.
        system_overrides: system configuration fields to replace.
        should_stop: called before each real rollout; the run stops there
            (resumable) when it returns true, e.g. at a wall-clock deadline.
        heartbeat: called on every progress event (stage start and end, each
            optimiser iteration), e.g. to tell a watchdog the run is alive.
        **options: any other option by its flat name (``max_rollouts``,
            ``policy_iterations``, ``cma_generations``, ...; ``simpilco learn --help``
            lists them): a shared field of :class:`~simpilco.learners.config.LearnerConfig`
            or an option of the learner's record (:mod:`simpilco.learners.options`).

    Returns:
        :class:`~simpilco.learners.loop.LearningResult`; its ``summary`` is
        ``summary.json``.

    Example:
        >>> result = learn("pendulum-spring/k100", "difference", seed=0, out="runs/demo")
        >>> result.success, result.rollouts_to_success  # doctest: +SKIP
    """
    config = LearnerConfig.build(
        learner,
        system=system,
        system_overrides=dict(system_overrides or {}),
        seed=seed,
        **options,
    )
    plant = get_system(config.system, **config.system_overrides)
    config = resolve_defaults(config, plant)
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{learner}-{system.replace('/', '-')}-seed{seed}-{stamp}"
    run = RunDirectory.create(out, config, _system_document(plant))
    enable_compilation_cache()
    return run_learning(run, plant, Reporter(quiet, heartbeat), should_stop)


def resume(
    path: str | os.PathLike,
    *,
    quiet: bool = False,
    should_stop: Callable[[], bool] | None = None,
    heartbeat: Callable[[], None] | None = None,
    **changes: Any,
) -> LearningResult:
    """Continue a run from its last completed rollout.

    Args:
        path: the run directory.
        quiet: print no progress.
        should_stop, heartbeat: as for :func:`learn`.
        **changes: configuration fields to change on the way (only
            ``max_rollouts``, ``confirm_rollouts`` and ``plots``; raising the
            budget of a finished run continues it).
    """
    run = open_run(path)
    allowed = {"max_rollouts", "confirm_rollouts", "plots"}
    bad = sorted(set(changes) - allowed)
    if bad:
        from simpilco.errors import ConfigError

        raise ConfigError(
            f"resume can only change {', '.join(sorted(allowed))}; got {', '.join(bad)}"
        )
    if changes:
        run.config = dataclasses.replace(run.config, **changes)
    plant = get_system(run.config.system, **run.config.system_overrides)
    _check_same_system(run, plant)
    enable_compilation_cache()
    return run_learning(run, plant, Reporter(quiet, heartbeat), should_stop)


def plot(path: str | os.PathLike) -> list[Path]:
    """Redraw every figure of a run directory; returns the files written."""
    from simpilco.learners.plots import plot_run

    run = open_run(path)
    return plot_run(run, get_system(run.config.system, **run.config.system_overrides))
