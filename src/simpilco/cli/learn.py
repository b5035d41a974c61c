"""``simpilco learn``, ``resume``, ``plot`` and ``export``: the commands on a run directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from simpilco.cli.common import add_system_args, parse_overrides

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
    from simpilco.learners.config import (
        CORRECTIONS,
        LEARNERS,
        REPLAN_SELECTIONS,
        RESIDUAL_METHODS,
        LearnerConfig,
    )

    defaults = LearnerConfig()
    add_system_args(p)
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


def _print_result(result: LearningResult) -> None:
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


def _interrupted(path: Path) -> int:
    """Tell where the recorded rollouts are and how to continue; exit code 130."""
    print(
        f"interrupted: every real rollout recorded so far is in {path}; "
        f"continue with `simpilco resume {path}`",
        file=sys.stderr,
    )
    return 130


def run_learn(args: argparse.Namespace) -> int:
    """Learn into a new run directory; 130 with the way to resume if interrupted."""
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
    except KeyboardInterrupt:
        return _interrupted(args.run)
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
