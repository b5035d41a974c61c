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
        console.print(f"every {family} system also has: {shared}\n", highlight=False, markup=False)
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
    from simpilco.learners.config import LEARNERS, LearnerConfig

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
        "cma_popsize",
        "cma_generations",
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
            "cma_popsize",
            "cma_generations",
            "cma_sigma",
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
