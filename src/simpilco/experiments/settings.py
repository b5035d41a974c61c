"""What a benchmark invocation runs: its validated settings and one spec per run."""

from __future__ import annotations

import json
import os
import shlex
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from simpilco.errors import ConfigError
from simpilco.experiments.suite import Suite, get_suite, is_pendulum
from simpilco.learners.config import LEARNERS, LearnerConfig, option_specs

__all__ = ["BenchmarkSettings", "RunSpec"]


@dataclass(frozen=True)
class RunSpec:
    """One run of a suite.

    Attributes:
        learner: ``pilco`` or ``difference``.
        system: a named system.
        seed: the run's seed.
        max_rollouts: its budget of real rollouts.
        wall_budget: its wall-clock budget (s), over all its sessions.
        path: its run directory.
        options: further :class:`~simpilco.learners.config.LearnerConfig` fields.
        checked: the names among ``options`` given on the command line
            (``--learner-option``); a half-finished run made with other
            values for them is not resumed.
    """

    learner: str
    system: str
    seed: int
    max_rollouts: int
    wall_budget: float
    path: str
    options: dict[str, Any] = field(default_factory=dict)
    checked: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``learner system seed k``, for progress lines."""
        return f"{self.learner} {self.system} seed {self.seed}"

    @property
    def status_path(self) -> Path:
        """The runner's record of the run, beside its run directory."""
        return Path(self.path).with_name(Path(self.path).name + ".json")


def _integer_at_least(name: str, value: Any, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


def _names(given: Iterable[str] | str) -> tuple[str, ...]:
    """A comma-separated list (or the names themselves), stripped."""
    return tuple(name.strip() for name in (given.split(",") if isinstance(given, str) else given))


def _chosen_learners(spec: Suite, given: Iterable[str] | str | None) -> tuple[str, ...]:
    """The learners asked for (the suite's own by default), each known and named once."""
    chosen = spec.learners if given is None else _names(given)
    if not chosen or any(name not in LEARNERS for name in chosen):
        raise ConfigError(
            f"--learners must be a comma-separated list of {', '.join(LEARNERS)}, "
            f"got {','.join(chosen)!r}"
        )
    if len(set(chosen)) != len(chosen):
        raise ConfigError(f"--learners names a learner twice: {','.join(chosen)!r}")
    return chosen


def _chosen_systems(spec: Suite, given: Iterable[str] | str | None) -> tuple[str, ...]:
    """The configurations asked for (every one of the suite's by default), a subset of its."""
    subset = spec.systems if given is None else _names(given)
    if not subset or any(name not in spec.systems for name in subset):
        raise ConfigError(
            f"--systems must be a comma-separated subset of the {spec.name} suite's "
            f"{', '.join(spec.systems)}, got {','.join(subset)!r}"
        )
    return subset


@dataclass(frozen=True)
class BenchmarkSettings:
    """A validated benchmark invocation (suite, learners, seeds, budgets, output).

    Build it with :meth:`resolve`, which fills what is not given from the
    suite's defaults and checks every field (a bad one is a
    :class:`~simpilco.errors.ConfigError` naming the option and its range).
    """

    suite: str
    learners: tuple[str, ...]
    seeds: int
    systems: tuple[str, ...]
    out: Path
    workers: int
    max_rollouts_pendulum: int
    max_rollouts_cartpole: int
    wall_budget: float
    learner_options: tuple[tuple[str, Any], ...] = ()
    ray_address: str | None = None
    ray_cpus: float = 1.0

    @classmethod
    def resolve(
        cls,
        suite: str = "thesis",
        *,
        learners: Iterable[str] | str | None = None,
        seeds: int | None = None,
        systems: Iterable[str] | str | None = None,
        out: str | os.PathLike | None = None,
        workers: int | None = None,
        max_rollouts_pendulum: int | None = None,
        max_rollouts_cartpole: int | None = None,
        wall_budget: float | None = None,
        learner_options: Iterable[str] | dict[str, Any] | None = None,
        ray_address: str | None = None,
        ray_cpus: float | None = None,
    ) -> BenchmarkSettings:
        """Settings from the suite's defaults and the options given.

        ``learner_options`` are :class:`~simpilco.learners.config.LearnerConfig`
        fields given to every run (``NAME=VALUE`` strings, the value read as
        JSON where it parses, or a dict), on top of the suite's own. With
        ``ray_address`` the runs are Ray tasks of ``ray_cpus`` CPUs each on that
        cluster (:mod:`~simpilco.experiments.ray_backend`) instead of ``workers``
        local processes.
        """
        spec = get_suite(suite)
        chosen = _chosen_learners(spec, learners)
        subset = _chosen_systems(spec, systems)
        budget = spec.wall_budget if wall_budget is None else wall_budget
        if isinstance(budget, bool) or not isinstance(budget, int | float) or not budget > 0:
            raise ConfigError(f"--wall-budget must be a number of seconds > 0, got {budget!r}")
        ray_address, cpus = _ray_options(ray_address, ray_cpus, workers)
        return cls(
            suite=spec.name,
            learners=chosen,
            seeds=_integer_at_least("--seeds", spec.seeds if seeds is None else seeds, 1),
            systems=tuple(dict.fromkeys(subset)),
            out=Path(out) if out is not None else Path("bench") / spec.name,
            workers=_integer_at_least(
                "--workers", (os.cpu_count() or 1) if workers is None else workers, 1
            ),
            max_rollouts_pendulum=_integer_at_least(
                "--max-rollouts-pendulum",
                spec.max_rollouts_pendulum
                if max_rollouts_pendulum is None
                else max_rollouts_pendulum,
                2,
            ),
            max_rollouts_cartpole=_integer_at_least(
                "--max-rollouts-cartpole",
                spec.max_rollouts_cartpole
                if max_rollouts_cartpole is None
                else max_rollouts_cartpole,
                2,
            ),
            wall_budget=float(budget),
            learner_options=_learner_options(learner_options),
            ray_address=ray_address,
            ray_cpus=cpus,
        )

    @property
    def suite_spec(self) -> Suite:
        """The :class:`~simpilco.experiments.suite.Suite` of these settings."""
        return get_suite(self.suite)

    def command(self) -> str:
        """The full command line that reproduces these settings, every option explicit."""
        return "simpilco " + shlex.join(_command_words(self))

    def runs(self) -> list[RunSpec]:
        """Every run, configuration by configuration, learner by learner, seed by seed."""
        suite = self.suite_spec
        options = {"plots": False, **suite.options, **dict(self.learner_options)}
        specs = {spec.name: spec for spec in option_specs()}

        def of(learner: str, names) -> list[str]:  # the options that apply to ``learner``
            return [name for name in names if learner in specs[name].learners]

        return [
            RunSpec(
                learner=learner,
                system=system,
                seed=seed,
                max_rollouts=self.max_rollouts_pendulum
                if is_pendulum(system)
                else self.max_rollouts_cartpole,
                wall_budget=self.wall_budget,
                path=str(self.out / "runs" / learner / system / f"seed{seed}"),
                options={name: options[name] for name in of(learner, options)},
                checked=tuple(of(learner, (name for name, _ in self.learner_options))),
            )
            for system in self.systems
            for learner in self.learners
            for seed in range(self.seeds)
        ]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (for ``benchmark.json``)."""
        data = asdict(self)
        data["learners"] = list(self.learners)
        data["systems"] = list(self.systems)
        data["out"] = str(self.out)
        data["learner_options"] = dict(self.learner_options)
        return data


def _command_words(settings: BenchmarkSettings) -> list[str]:
    """The words of :meth:`BenchmarkSettings.command`."""
    return [
        "benchmark",
        "--suite",
        settings.suite,
        "--learners",
        ",".join(settings.learners),
        "--seeds",
        str(settings.seeds),
        "--systems",
        ",".join(settings.systems),
        "--out",
        str(settings.out),
        *(
            ("--workers", str(settings.workers))
            if settings.ray_address is None
            else ("--ray", settings.ray_address, "--ray-cpus", f"{settings.ray_cpus:g}")
        ),
        "--max-rollouts-pendulum",
        str(settings.max_rollouts_pendulum),
        "--max-rollouts-cartpole",
        str(settings.max_rollouts_cartpole),
        "--wall-budget",
        f"{settings.wall_budget:g}",
        *(
            arg
            for name, value in settings.learner_options
            for arg in ("--learner-option", f"{name}={json.dumps(value)}")
        ),
    ]


def _ray_options(
    address: str | None, cpus: float | None, workers: int | None
) -> tuple[str | None, float]:
    """The checked ``--ray`` address and ``--ray-cpus`` (ConfigErrors name the option)."""
    if address is None and cpus is not None:
        raise ConfigError("--ray-cpus applies to --ray runs only; give --ray ADDRESS too")
    if address is not None and workers is not None:
        raise ConfigError(
            "--workers sets the local process pool; with --ray the cluster runs as many "
            "runs at once as its CPUs allow (--ray-cpus each)"
        )
    cpus = 1.0 if cpus is None else cpus
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not cpus > 0:
        raise ConfigError(f"--ray-cpus must be a number of CPUs > 0, got {cpus!r}")
    if address is not None and not str(address).strip():
        raise ConfigError("--ray must be a Ray cluster address or auto, got ''")
    return (None if address is None else str(address).strip()), float(cpus)


_FIXED_BY_THE_RUNNER = ("learner", "system", "seed", "max_rollouts", "system_overrides", "plots")


def _learner_options(given: Iterable[str] | dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """Parse and check ``NAME=VALUE`` learner options (each a ConfigError if bad)."""
    if given is None:
        return ()
    if isinstance(given, dict):
        pairs = list(given.items())
    else:
        pairs = []
        for item in given:
            name, sep, text = item.partition("=")
            if not sep or not name.strip():
                raise ConfigError(f"--learner-option must be NAME=VALUE, got {item!r}")
            try:
                value = json.loads(text)
            except json.JSONDecodeError:
                value = text
            pairs.append((name.strip(), value))
    specs = {spec.name: spec for spec in option_specs()}
    for name, value in pairs:
        if name not in specs or name in _FIXED_BY_THE_RUNNER:
            allowed = sorted(set(specs) - set(_FIXED_BY_THE_RUNNER))
            raise ConfigError(
                f"--learner-option {name!r} is not a learner option the benchmark can set; "
                f"choose from {', '.join(allowed)}"
            )
        # every value in its range, or a ConfigError naming it
        LearnerConfig.build(specs[name].learners[0], **{name: value})
    return tuple(sorted(dict(pairs).items()))
