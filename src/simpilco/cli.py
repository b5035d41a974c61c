"""The ``simpilco`` command line.

Each subcommand is a :class:`Command` in :data:`COMMANDS`: a function that
adds its arguments to a parser and a function that runs it and returns the
exit code. Adding a subcommand means writing those two functions and one
table entry. Errors that simpilco raises on purpose (bad configuration, an
unknown system) are printed as ``error: <message>`` with exit code 2 and no
traceback. matplotlib and rich load inside the commands that use them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from simpilco.errors import ConfigError, SimpilcoError
from simpilco.systems.side_by_side import POLICIES

__all__ = ["COMMANDS", "Command", "main"]


@dataclass(frozen=True)
class Command:
    """A subcommand: ``configure(parser)`` adds arguments, ``run(args)`` returns the exit code."""

    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _parse_value(text: str) -> object:
    """``"20"`` -> 20, ``"0.5"`` -> 0.5, ``"0,0.1"`` -> (0.0, 0.1); anything else stays text."""
    if "," in text:
        return tuple(_parse_value(t) for t in text.split(","))
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_overrides(items: Sequence[str]) -> dict[str, object]:
    """Turn ``["k=150", "substeps=20"]`` into ``{"k": 150, "substeps": 20}``."""
    out: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--set expects FIELD=VALUE, got {item!r}")
        out[name.strip()] = _parse_value(value.strip())
    return out


def _add_system_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--system",
        default="pendulum-spring/k100",
        help="named system (see `simpilco systems`); default %(default)s",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="replace a configuration field, e.g. --set k=150 (repeatable)",
    )


# ---- systems ------------------------------------------------------------------


def _configure_systems(p: argparse.ArgumentParser) -> None:
    del p


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)


def _run_systems(args: argparse.Namespace) -> int:
    import dataclasses

    from rich import box
    from rich.console import Console
    from rich.table import Table

    from simpilco.systems import get_system, system_names
    from simpilco.systems.registry import ALIASES, DESCRIPTIONS

    console = Console()
    systems = [get_system(n) for n in system_names()]
    headers = {"k": "k", "u_max": "u_max", "dt": "dt", "duration": "T"}
    for family in dict.fromkeys(s.physics.family for s in systems):
        members = [s for s in systems if s.physics.family == family]
        fields = [f.name for f in dataclasses.fields(members[0].config)]
        value = {f: [getattr(m.config, f) for m in members] for f in fields}
        columns = [*headers, *(f for f in fields if f not in headers and len(set(value[f])) > 1)]
        table = Table(title=f"{family} systems", title_justify="left", box=box.SIMPLE_HEAD)
        table.add_column("name", no_wrap=True)
        for f in columns:
            table.add_column(headers.get(f, f), justify="right")
        table.add_column("H", justify="right")
        table.add_column("simplified model omits")
        for i, s in enumerate(members):
            cells = [_fmt(value[f][i]) for f in columns]
            table.add_row(s.name, *cells, str(s.horizon), DESCRIPTIONS[s.name])
        console.print(table)
        shared = ", ".join(f"{f}={_fmt(value[f][0])}" for f in fields if f not in columns)
        console.print(f"every {family} system also has: {shared}", highlight=False, markup=False)
        for s in members:
            if s.model_error:
                wrong = ", ".join(f"{f}={_fmt(v)}" for f, v in s.model_error)
                line = f"simplified model of {s.name}: {wrong}"
                console.print(line, highlight=False, markup=False)
        console.print()
    aliases = ", ".join(f"{a} = {t}" for a, t in ALIASES.items())
    console.print(f"aliases: {aliases}", highlight=False, markup=False)
    console.print(
        "k stiffness [N/m], u_max control limit, dt control period [s], T duration [s], "
        "H = T/dt steps; change any field with --set FIELD=VALUE",
        highlight=False,
        markup=False,
    )
    return 0


# ---- simulate -----------------------------------------------------------------


def _configure_simulate(p: argparse.ArgumentParser) -> None:
    _add_system_args(p)
    p.add_argument(
        "--policy",
        choices=POLICIES,
        default="swing",
        help="swing: energy-pumping feedback to the top; random: uniform in ±u_max held "
        "per period; zero: no input (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/simulate"),
        help="output folder (default %(default)s)",
    )


def _run_simulate(args: argparse.Namespace) -> int:
    from simpilco.systems import get_system
    from simpilco.systems.side_by_side import plot_side_by_side, side_by_side

    system = get_system(args.system, **parse_overrides(args.overrides))
    result = side_by_side(system, args.policy, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    png, npz = args.out / "simulate.png", args.out / "simulate.npz"
    result.to_npz(npz)
    plot_side_by_side(result, system, png)
    gap = abs(result.real[-1] - result.simplified[-1])
    print(f"{system.name}: {system.horizon} steps of {system.dt:g} s, policy {args.policy}")
    for name, g in zip(system.state_names, gap, strict=True):
        print(f"  final |real - simplified| {name}: {g:.3g}")
    print(f"wrote {png}")
    print(f"wrote {npz}")
    return 0


# ---- learn, resume, plot ----------------------------------------------------------


def _configure_learn(p: argparse.ArgumentParser) -> None:
    from simpilco.learners.config import (
        CORRECTIONS,
        LEARNERS,
        REPLAN_SELECTIONS,
        RESIDUAL_METHODS,
        LearnerConfig,
    )

    defaults = LearnerConfig()
    _add_system_args(p)
    p.add_argument(
        "--learner",
        default=defaults.learner,
        help=f"one of {', '.join(LEARNERS)} (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory, new or empty (default runs/<learner>-<system>-seed<seed>-<time>)",
    )
    p.add_argument(
        "--max-rollouts",
        type=int,
        default=defaults.max_rollouts,
        help="budget of real rollouts, initial ones included (default %(default)s)",
    )
    p.add_argument(
        "--confirm",
        dest="confirm_rollouts",
        type=int,
        default=defaults.confirm_rollouts,
        help="further iterations after the first success (default %(default)s)",
    )
    for name in (
        "initial_rollouts",
        "n_centres",
        "policy_iterations",
        "gp_restarts",
        "gp_iterations",
        "inducing_inputs",
        "cma_popsize",
        "cma_generations",
        "cma_refine_iterations",
    ):
        p.add_argument(
            "--" + name.replace("_", "-"),
            type=int,
            default=getattr(defaults, name),
            help="see LearnerConfig (default %(default)s)",
        )
    p.add_argument(
        "--cma-sigma",
        type=float,
        default=defaults.cma_sigma,
        help="initial CMA-ES step size (default %(default)s)",
    )
    p.add_argument(
        "--plain-cma",
        dest="cma_anchor",
        action="store_false",
        help="difference: plain CMA-ES on every policy parameter (the thesis') instead of "
        "the goal-LQR-anchored search",
    )
    p.add_argument(
        "--residual-moments",
        choices=RESIDUAL_METHODS,
        default=defaults.residual_moments,
        help="residual: push the state distribution through the simplified model by "
        "linearisation or the unscented transform (default %(default)s)",
    )
    p.add_argument(
        "--correction",
        choices=CORRECTIONS,
        default=defaults.correction,
        help="residual: fit a force on the actuated coordinates before the GP (force) or "
        "not (none) (default %(default)s)",
    )
    p.add_argument(
        "--no-replan",
        dest="replan",
        action="store_false",
        help="residual: do not rerun CMA-ES on the corrected model each iteration",
    )
    p.add_argument(
        "--replan-select",
        choices=REPLAN_SELECTIONS,
        default=defaults.replan_select,
        help="residual: pick the replanned policy by its predicted J (predicted) or by "
        "sampled rollouts of the corrected model and GP mean (sampled) (default %(default)s)",
    )
    p.add_argument(
        "--reference-inputs",
        action="store_true",
        help="difference: the GP also sees the reference state x^A_t (beyond the thesis)",
    )
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--quiet", action="store_true", help="print no progress")


def _print_result(result) -> None:
    s = result.summary
    outcome = (
        f"success after {s['rollouts_to_success']} real rollout(s)"
        if s["success"]
        else f"no success within {s['rollouts']} real rollout(s)"
    )
    print(f"{s['learner']} on {s['system']} (seed {s['seed']}): {outcome}")
    print(
        f"  real interaction {s['interaction_seconds']:.1f} s; wall {s['wall_seconds']:.1f} s "
        f"(GP {s['gp_seconds']:.1f} s, policy {s['policy_seconds']:.1f} s, "
        f"other {s['other_seconds']:.1f} s)"
    )
    print(f"  run directory: {result.run_dir}")
    print(f"  figures: {result.run_dir / 'figures'}")


def _interrupted(path) -> int:
    print(
        f"interrupted: every real rollout recorded so far is in {path}; "
        f"continue with `simpilco resume {path}`",
        file=sys.stderr,
    )
    return 130


def _run_learn(args: argparse.Namespace) -> int:
    import time

    from simpilco.learners import learn

    out = args.out
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = (
            Path("runs") / f"{args.learner}-{args.system.replace('/', '-')}-seed{args.seed}-{stamp}"
        )
    options = {
        name: getattr(args, name)
        for name in (
            "max_rollouts",
            "confirm_rollouts",
            "initial_rollouts",
            "n_centres",
            "policy_iterations",
            "gp_restarts",
            "gp_iterations",
            "inducing_inputs",
            "cma_popsize",
            "cma_generations",
            "cma_refine_iterations",
            "cma_sigma",
            "cma_anchor",
            "residual_moments",
            "reference_inputs",
            "correction",
            "replan",
            "replan_select",
        )
    }
    try:
        result = learn(
            args.system,
            args.learner,
            args.seed,
            out,
            quiet=args.quiet,
            system_overrides=parse_overrides(args.overrides),
            plots=not args.no_plots,
            **options,
        )
    except KeyboardInterrupt:
        return _interrupted(out)
    _print_result(result)
    return 0


def _configure_resume(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="the run directory to continue")
    p.add_argument(
        "--max-rollouts", type=int, default=None, help="raise the budget of real rollouts"
    )
    p.add_argument("--quiet", action="store_true", help="print no progress")


def _run_resume(args: argparse.Namespace) -> int:
    from simpilco.learners import resume

    changes = {} if args.max_rollouts is None else {"max_rollouts": args.max_rollouts}
    try:
        result = resume(args.run, quiet=args.quiet, **changes)
    except KeyboardInterrupt:
        return _interrupted(args.run)
    _print_result(result)
    return 0


def _configure_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="the run directory to draw")


def _run_plot(args: argparse.Namespace) -> int:
    from simpilco.learners import plot

    for path in plot(args.run):
        print(f"wrote {path}")
    return 0


# ---- benchmark, benchmark-report ------------------------------------------------------


def _configure_benchmark(p: argparse.ArgumentParser) -> None:
    from simpilco.experiments.suite import SUITES

    p.add_argument(
        "--suite",
        default=None,
        help=f"one of {', '.join(SUITES)} (default thesis; --quick means quick)",
    )
    p.add_argument(
        "--learners", default=None, help="comma-separated learners (default pilco,difference)"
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
        "--quick",
        action="store_true",
        help="the quick suite: one seed, tiny budgets, a few minutes",
    )
    p.add_argument(
        "--report-only", action="store_true", help="run nothing; rewrite the report of --out"
    )


def _run_benchmark(args: argparse.Namespace) -> int:
    from simpilco.experiments import BenchmarkSettings, run_benchmark

    if args.quick and args.suite not in (None, "quick"):
        raise ConfigError(
            f"--quick runs the quick suite; it cannot be combined with --suite {args.suite}"
        )
    suite = "quick" if args.quick else (args.suite or "thesis")
    settings = BenchmarkSettings.resolve(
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
    )
    if args.report_only:
        return _write_benchmark_report(settings.out)
    try:
        outcomes = run_benchmark(settings)
    except KeyboardInterrupt:
        print(f"interrupted; continue with: {settings.command()}", file=sys.stderr)
        return 130
    errors = [o for o in outcomes if o.state == "error"]
    for outcome in errors:
        print(f"error in {outcome.spec.path}: {outcome.message}", file=sys.stderr)
    return 1 if errors else 0


def _write_benchmark_report(out: Path) -> int:
    from simpilco.experiments import write_report

    if not (out / "runs").is_dir():
        raise ConfigError(f"{out} is not a benchmark directory (no runs/ in it)")
    for path in write_report(out):
        print(f"wrote {path}")
    return 0


def _configure_benchmark_report(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", type=Path, help="the benchmark directory (its --out)")


def _run_benchmark_report(args: argparse.Namespace) -> int:
    return _write_benchmark_report(args.out)


# ---- export ------------------------------------------------------------------------


def _configure_export(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="the run directory")
    p.add_argument(
        "--out", type=Path, default=Path("policy.npz"), help="policy file (default %(default)s)"
    )
    p.add_argument(
        "--rollout",
        type=int,
        default=None,
        help="export the policy that ran real rollout N (default: the last one)",
    )


def _run_export(args: argparse.Namespace) -> int:
    from simpilco.export import EVALUATOR, export_run

    path, index = export_run(args.run, args.out, args.rollout)
    print(f"wrote {path} (the policy of real rollout {index})")
    print(f"evaluate it with NumPy alone: {EVALUATOR}")
    return 0


COMMANDS: dict[str, Command] = {
    "systems": Command(
        "list every named system with its parameters", _configure_systems, _run_systems
    ),
    "simulate": Command(
        "run the real system and the simplified model side by side; write a plot and the data",
        _configure_simulate,
        _run_simulate,
    ),
    "learn": Command(
        "learn a controller for the real system in few real rollouts", _configure_learn, _run_learn
    ),
    "resume": Command(
        "continue a run from its last recorded rollout", _configure_resume, _run_resume
    ),
    "plot": Command("redraw every figure of a run directory", _configure_plot, _run_plot),
    "export": Command(
        "write a run's policy to a small file that NumPy alone evaluates",
        _configure_export,
        _run_export,
    ),
    "benchmark": Command(
        "run a benchmark suite (the thesis' chapter 4 over seeds), resumable, then report",
        _configure_benchmark,
        _run_benchmark,
    ),
    "benchmark-report": Command(
        "rewrite results.csv, report.md and figures of a benchmark directory",
        _configure_benchmark_report,
        _run_benchmark_report,
    ),
}
"""Subcommand name -> :class:`Command`."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="simpilco",
        description="Data-efficient RL with a simplified physics model (PILCO and the "
        "difference/residual GP methods).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, cmd in COMMANDS.items():
        cmd.configure(sub.add_parser(name, help=cmd.help, description=cmd.help))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (2 for a simpilco error)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command].run(args)
    except SimpilcoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
