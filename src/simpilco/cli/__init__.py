"""The ``simpilco`` command line.

Each subcommand is a :class:`Command` in :data:`COMMANDS`: a function that
adds its arguments to a parser and a function that runs it and returns the
exit code. Adding a subcommand means writing those two functions (in the
module of its kind: :mod:`~simpilco.cli.systems`, :mod:`~simpilco.cli.learn`,
:mod:`~simpilco.cli.benchmark`) and one table entry. Errors that simpilco
raises on purpose (bad configuration, an unknown system) are printed as
``error: <message>`` with exit code 2 and no traceback.

:func:`main` adds the arguments of the one subcommand named on the command
line only, and every command imports what it computes with (JAX, matplotlib,
rich) inside its run function, so ``simpilco --help`` and ``simpilco COMMAND
--help`` answer without loading them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

from simpilco import __version__
from simpilco.cli import benchmark, learn, systems
from simpilco.cli.common import parse_overrides
from simpilco.errors import SimpilcoError
from simpilco.interrupts import exit_code, interrupt_signals

__all__ = ["COMMANDS", "Command", "build_parser", "main", "parse_overrides"]


@dataclass(frozen=True)
class Command:
    """A subcommand: ``configure(parser)`` adds arguments, ``run(args)`` returns the exit code."""

    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {
    "systems": Command(
        "list every named system with its parameters",
        systems.configure_systems,
        systems.run_systems,
    ),
    "simulate": Command(
        "run the real system and the simplified model side by side; write a plot and the data",
        systems.configure_simulate,
        systems.run_simulate,
    ),
    "learn": Command(
        "learn a controller for the real system in few real rollouts",
        learn.configure_learn,
        learn.run_learn,
    ),
    "resume": Command(
        "continue a run from its last recorded rollout", learn.configure_resume, learn.run_resume
    ),
    "plot": Command("redraw every figure of a run directory", learn.configure_plot, learn.run_plot),
    "export": Command(
        "write a run's policy to a small file that NumPy alone evaluates",
        learn.configure_export,
        learn.run_export,
    ),
    "benchmark": Command(
        "run a benchmark suite (the thesis' chapter 4 over seeds), resumable, then report",
        benchmark.configure_benchmark,
        benchmark.run_benchmark,
    ),
    "benchmark-report": Command(
        "rewrite results.csv, report.md and figures of a benchmark directory",
        benchmark.configure_benchmark_report,
        benchmark.run_benchmark_report,
    ),
}
"""Subcommand name -> :class:`Command`."""


def build_parser(configured: Collection[str] = tuple(COMMANDS)) -> argparse.ArgumentParser:
    """The argument parser: every subcommand of :data:`COMMANDS` listed, with the
    arguments of those in ``configured`` (all of them unless told otherwise)."""
    parser = argparse.ArgumentParser(
        prog="simpilco",
        description="Data-efficient RL with a simplified physics model (PILCO and the "
        "difference/residual GP methods).",
    )
    parser.add_argument("--version", action="version", version=f"simpilco {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, cmd in COMMANDS.items():
        command_parser = sub.add_parser(name, help=cmd.help, description=cmd.help)
        if name in configured:
            cmd.configure(command_parser)
    return parser


def _named_command(argv: Sequence[str]) -> tuple[str, ...]:
    """The subcommand ``argv`` names: its first word that is not an option (the top-level
    options take no value), or none."""
    first = next((word for word in argv if not word.startswith("-")), None)
    return (first,) if first in COMMANDS else ()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (2 for a simpilco error)."""
    words = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(_named_command(words)).parse_args(words)
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        with interrupt_signals():  # SIGTERM stops a command as Ctrl-C does; neither is lost
            return COMMANDS[args.command].run(args)
    except KeyboardInterrupt as interrupt:  # a command with nothing to resume
        print("interrupted", file=sys.stderr)
        return exit_code(interrupt)
    except SimpilcoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
