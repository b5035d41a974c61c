"""``simpilco learn``, ``resume``, ``plot`` and ``export``: the commands on a run directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from simpilco.cli.common import add_system_args, parse_overrides
from simpilco.cli.options import add_option_flags, given_options
from simpilco.interrupts import exit_code

if TYPE_CHECKING:
    from simpilco.learners import LearningResult

__all__ = [
    "configure_export",
    "configure_learn",
    "configure_plot",
    "configure_resume",
    "run_export",
    "run_learn",
    "run_plot",
    "run_resume",
]


def configure_learn(p: argparse.ArgumentParser) -> None:
    """The system, learner, seed and run directory, then one flag per learner option."""
    from simpilco.learners.config import LEARNERS, LearnerConfig, option_specs

    add_system_args(p)
    p.add_argument(
        "--learner",
        default=LearnerConfig().learner,
        help=f"one of {', '.join(LEARNERS)} (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory, new or empty (default runs/<learner>-<system>-seed<seed>-<time>)",
    )
    p.add_argument("--quiet", action="store_true", help="print no progress")
    add_option_flags(p, option_specs(), LEARNERS)


def _print_result(result: LearningResult) -> None:
    s = result.summary
    outcome = (
        f"success after {s['rollouts_to_success']} real rollout(s)"
        if s["success"]
        else f"no success within {s['rollouts']} real rollout(s)"
    )
    print(f"{s['learner']} on {s['system']} (seed {s['seed']}): {outcome}")
    print(
        f"  real interaction {s['interaction_seconds']:.1f} {s['time_unit']}; "
        f"wall {s['wall_seconds']:.1f} s "
        f"(GP {s['gp_seconds']:.1f} s, policy {s['policy_seconds']:.1f} s, "
        f"other {s['other_seconds']:.1f} s)"
    )
    print(f"  run directory: {result.run_dir}")
    print(f"  figures: {result.run_dir / 'figures'}")


def _interrupted(path: Path, interrupt: KeyboardInterrupt) -> int:
    """Tell where the recorded rollouts are and how to continue; exit code 130 (Ctrl-C) or 143
    (SIGTERM)."""
    print(
        f"interrupted: every real rollout recorded so far is in {path}; "
        f"continue with `simpilco resume {path}`",
        file=sys.stderr,
    )
    return exit_code(interrupt)


def run_learn(args: argparse.Namespace) -> int:
    """Learn into a new run directory; 130 (143 on SIGTERM) with the way to resume if
    interrupted."""
    import time

    from simpilco.learners import learn
    from simpilco.learners.config import option_specs

    out = args.out
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = (
            Path("runs") / f"{args.learner}-{args.system.replace('/', '-')}-seed{args.seed}-{stamp}"
        )
    try:
        result = learn(
            args.system,
            args.learner,
            args.seed,
            out,
            quiet=args.quiet,
            system_overrides=parse_overrides(args.overrides),
            **given_options(args, option_specs()),
        )
    except KeyboardInterrupt as interrupt:
        return _interrupted(out, interrupt)
    _print_result(result)
    return 0


def configure_resume(p: argparse.ArgumentParser) -> None:
    """The run directory, a raised rollout budget and ``--quiet``."""
    p.add_argument("run", type=Path, help="the run directory to continue")
    p.add_argument(
        "--max-rollouts", type=int, default=None, help="raise the budget of real rollouts"
    )
    p.add_argument("--quiet", action="store_true", help="print no progress")


def run_resume(args: argparse.Namespace) -> int:
    """Continue the run from its last recorded rollout."""
    from simpilco.learners import resume

    changes = {} if args.max_rollouts is None else {"max_rollouts": args.max_rollouts}
    try:
        result = resume(args.run, quiet=args.quiet, **changes)
    except KeyboardInterrupt as interrupt:
        return _interrupted(args.run, interrupt)
    _print_result(result)
    return 0


def configure_plot(p: argparse.ArgumentParser) -> None:
    """The run directory."""
    p.add_argument("run", type=Path, help="the run directory to draw")


def run_plot(args: argparse.Namespace) -> int:
    """Redraw the run's figures and name each file written."""
    from simpilco.learners import plot

    for path in plot(args.run):
        print(f"wrote {path}")
    return 0


def configure_export(p: argparse.ArgumentParser) -> None:
    """The run directory, the policy file and which rollout's policy."""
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


def run_export(args: argparse.Namespace) -> int:
    """Write the policy file and say how NumPy alone evaluates it."""
    from simpilco.export import EVALUATOR, export_run

    path, index = export_run(args.run, args.out, args.rollout)
    print(f"wrote {path} (the policy of real rollout {index})")
    print(f"evaluate it with NumPy alone: {EVALUATOR}")
    return 0
