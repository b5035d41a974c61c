"""``simpilco benchmark`` and ``simpilco benchmark-report``.

This is the one module of the command line that imports
:mod:`simpilco.experiments`, and only inside the functions that need it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import ModuleType

from simpilco.errors import ConfigError
from simpilco.interrupts import exit_code

__all__ = [
    "configure_benchmark",
    "configure_benchmark_report",
    "run_benchmark",
    "run_benchmark_report",
]


def _package() -> ModuleType:
    """The experiment suite package, imported when a command first needs it (it loads JAX)."""
    import simpilco.experiments as package

    return package


def configure_benchmark(p: argparse.ArgumentParser) -> None:
    """Suite, learners, seeds, budgets, workers and per-run learner options."""
    suites = _package().SUITES

    p.add_argument(
        "--suite",
        default=None,
        help=f"one of {', '.join(suites)} (default thesis; --quick means quick)",
    )
    p.add_argument(
        "--learners",
        default=None,
        help="comma-separated learners (default: the suite's, e.g. pilco,difference,residual "
        "for thesis)",
    )
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 per configuration")
    p.add_argument(
        "--systems", default=None, help="comma-separated subset of the suite's configurations"
    )
    p.add_argument(
        "--out", type=Path, default=None, help="benchmark directory (default bench/<suite>)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="runs at once, each in its own process (default: the number of CPUs)",
    )
    p.add_argument(
        "--max-rollouts-pendulum",
        type=int,
        default=None,
        help="real-rollout budget of a pendulum run (thesis suite: 15)",
    )
    p.add_argument(
        "--max-rollouts-cartpole",
        type=int,
        default=None,
        help="real-rollout budget of a cart-pole run (thesis suite: 25)",
    )
    p.add_argument(
        "--wall-budget",
        type=float,
        default=None,
        metavar="S",
        help="wall-clock budget of one run in seconds, checked between iterations",
    )
    p.add_argument(
        "--learner-option",
        dest="learner_options",
        action="append",
        default=None,
        metavar="NAME=VALUE",
        help="a learner configuration field for every run, e.g. inducing_inputs=300 "
        "(repeatable; see `simpilco learn --help`)",
    )
    p.add_argument(
        "--ray",
        dest="ray_address",
        nargs="?",
        const="auto",
        default=None,
        metavar="ADDRESS",
        help="run every run as a task on the Ray cluster at ADDRESS (default auto: the one "
        "`ray start` began on this machine); --out must be on storage every node sees at the "
        "same path (needs pip install 'simpilco[ray]')",
    )
    p.add_argument(
        "--ray-cpus",
        type=float,
        default=None,
        metavar="N",
        help="CPUs a run takes on the Ray cluster (default 1)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="the quick suite: one seed, tiny budgets, a few minutes",
    )
    p.add_argument(
        "--report-only", action="store_true", help="run nothing; rewrite the report of --out"
    )


def run_benchmark(args: argparse.Namespace) -> int:
    """Run every missing run of the suite (resumable); 1 if any run failed."""
    package = _package()

    if args.quick and args.suite not in (None, "quick"):
        raise ConfigError(
            f"--quick runs the quick suite; it cannot be combined with --suite {args.suite}"
        )
    suite = "quick" if args.quick else (args.suite or "thesis")
    settings = package.BenchmarkSettings.resolve(
        suite,
        learners=args.learners,
        seeds=args.seeds,
        systems=args.systems,
        out=args.out,
        workers=args.workers,
        max_rollouts_pendulum=args.max_rollouts_pendulum,
        max_rollouts_cartpole=args.max_rollouts_cartpole,
        wall_budget=args.wall_budget,
        learner_options=args.learner_options,
        ray_address=args.ray_address,
        ray_cpus=args.ray_cpus,
    )
    if args.report_only:
        return _write_benchmark_report(settings.out)
    try:
        outcomes = package.run_benchmark(settings)
    except KeyboardInterrupt as interrupt:
        print(f"interrupted; continue with: {settings.command()}", file=sys.stderr)
        return exit_code(interrupt)
    errors = [o for o in outcomes if o.state == "error"]
    for outcome in errors:
        print(f"error in {outcome.spec.path}: {outcome.message}", file=sys.stderr)
    return 1 if errors else 0


def _write_benchmark_report(out: Path) -> int:
    if not (out / "runs").is_dir():
        raise ConfigError(f"{out} is not a benchmark directory (no runs/ in it)")
    for path in _package().write_report(out):
        print(f"wrote {path}")
    return 0


def configure_benchmark_report(p: argparse.ArgumentParser) -> None:
    """The benchmark directory."""
    p.add_argument("out", type=Path, help="the benchmark directory (its --out)")


def run_benchmark_report(args: argparse.Namespace) -> int:
    """Rewrite the report of the benchmark directory."""
    return _write_benchmark_report(args.out)
