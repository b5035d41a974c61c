"""The learning loop shared by every learner.

Record the real rollout, learn a model of the data, train its GP, improve
the policy on it, run it on the real system, record; until a rollout
succeeds (and ``confirm_rollouts`` more), the rollout budget is spent, or
``should_stop`` says so. What differs between learners (their first policy,
their model, their improvement step) is a
:class:`~simpilco.learners.strategies.protocol.Learner` strategy from
:data:`~simpilco.learners.strategies.STRATEGIES`.

Every real rollout is written to the run directory before anything else
happens with it. Each random choice is seeded from ``(seed, rollout
index, purpose)``, so a resumed run continues exactly as an uninterrupted
one would.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost
from simpilco.learners.cma_start import with_popsize
from simpilco.learners.compile_watch import CompileWatch
from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.model_fit import fit_dynamics_gp
from simpilco.learners.options import CMAOptions
from simpilco.learners.policy_search import default_policy_iterations
from simpilco.learners.progress import Reporter
from simpilco.learners.recording import (
    coverage_metrics,
    last_gp_optimum,
    latest_policy_params,
    metrics_line,
    record_real_rollout,
)
from simpilco.learners.strategies import FirstPolicy, LearnedModel, Learner, strategy
from simpilco.runs import RolloutRecord, RunDirectory
from simpilco.systems import LearningSystem

__all__ = [
    "RUN_STATES",
    "LearningResult",
    "learning_context",
    "model_of",
    "resolve_defaults",
    "run_centres",
    "run_learning",
    "run_state",
    "summarise",
]

RUN_STATES = {
    "running": "the loop is running (or was killed before it could say otherwise)",
    "finished": "a rollout succeeded and the confirmations asked for followed",
    "budget": "the budget of real rollouts is spent without finishing",
    "stopped": "stopped between rollouts by its caller (a wall-clock budget)",
    "interrupted": "interrupted by Ctrl-C or an error; resume continues it",
}
"""``summary.json``'s ``state``: where the run stands."""


def run_state(config: LearnerConfig, metrics: list[dict]) -> str:
    """``"finished"``, ``"budget"`` or ``"running"`` (more rollouts to make) for a run with
    the metrics lines ``metrics`` under ``config``'s budget and confirmations."""
    first = next((m["rollout"] for m in metrics if m["success"]), None)
    if first is not None and len(metrics) >= first + 1 + config.confirm_rollouts:
        return "finished"
    if len(metrics) >= config.max_rollouts:
        return "budget"
    return "running"


def resolve_defaults(config: LearnerConfig, system: LearningSystem) -> LearnerConfig:
    """``config`` as it will run on ``system``, so that a run directory records what ran
    even if the defaults change later: the 0-means-default fields (``n_centres``,
    ``policy_iterations``, ``cma_popsize``) replaced by the values they stand for, and a
    CMA-ES search asked to anchor at the goal made plain on a system without a goal state.

    Raises:
        ConfigError: the learner's options cannot run on ``system``
            (:meth:`~simpilco.learners.strategies.protocol.Learner.check`).
    """
    learner = strategy(config.learner)
    learner.check(config, system)
    options = config.options
    n_centres = config.n_centres or learner.default_centres(system)
    searches = {}
    for f in dataclasses.fields(options):
        if isinstance(value := getattr(options, f.name), CMAOptions):
            search = value.for_system(system.goal_state)
            searches[f.name] = with_popsize(search, system, n_centres)
    return dataclasses.replace(
        config,
        n_centres=n_centres,
        policy_iterations=config.policy_iterations or default_policy_iterations(system),
        options=dataclasses.replace(options, **searches),
    )


def run_centres(run: RunDirectory, system: LearningSystem) -> int:
    """RBF centres of a run's policy: its configuration's; for a run made
    before they were written down (``n_centres = 0``), those of the policies
    it saved; else the current default."""
    config = run.config
    if config.n_centres:
        return config.n_centres
    for file in sorted(run.path.glob("policies/policy_*.npz")):
        return int(run.load_arrays(file.relative_to(run.path).as_posix())["centres"].shape[0])
    stored = run.load_arrays("reference.npz")
    if stored is not None:  # flat RBF parameters: N (P + F) + F P numbers
        P = system.state_dim + len(system.angle_indices)
        F = system.control_dim
        return (stored["theta"].size - F * P) // (P + F)
    return strategy(config.learner).default_centres(system)


@dataclass(frozen=True)
class LearningResult:
    """What a run produced.

    Attributes:
        run_dir: the run directory.
        summary: the content of ``summary.json``.
        policy: the policy's static description.
        params: parameters of the last policy run on the real system
            (``None`` if only random rollouts were made).
    """

    run_dir: Path
    summary: dict[str, Any]
    policy: RBFPolicy
    params: RBFParams | None

    @property
    def success(self) -> bool:
        """Whether a real rollout met the success test."""
        return bool(self.summary["success"])

    @property
    def rollouts_to_success(self) -> int | None:
        """Real rollouts until the first success, initial ones included."""
        return self.summary["rollouts_to_success"]

    def act(self, state) -> np.ndarray:
        """Control of the last policy at a state (NumPy in, NumPy out)."""
        if self.params is None:
            raise ValueError("this run has no optimised policy yet")
        return np.asarray(self.policy(self.params, jnp.asarray(state, dtype=float)))


def model_of(
    learner: Learner, ctx: LearningContext, first: FirstPolicy | None, records
) -> tuple[LearnedModel, np.ndarray, np.ndarray]:
    """``learner``'s model of the rollouts of ``records`` that did not fail, with its GP's
    training inputs and targets."""
    usable = [r for r in records if not r.failed]
    if not usable:
        raise RuntimeError("every recorded rollout failed; nothing to train the GP on")
    learned = learner.learn_model(ctx, first, usable)
    inputs, targets = learned.model.training_data([r.trajectory for r in usable], ctx.angles)
    return learned, inputs, targets


class _Loop:
    """One run of the loop: the context, the learner, the records so far."""

    def __init__(self, ctx: LearningContext, learner: Learner, should_stop=None):
        self.ctx = ctx
        self.learner = learner
        self.should_stop = should_stop
        self.n_initial = learner.initial_rollouts(ctx.config)
        self._act = jax.jit(ctx.policy.__call__)

    def run(self) -> LearningResult:
        metrics: list[dict] = []
        try:
            return self._run(metrics)
        except BaseException:  # Ctrl-C, an error: the summary says so, every record stays
            if metrics:
                self._write_summary(metrics, "interrupted")
            raise

    def _write_summary(self, metrics: list[dict], state: str) -> dict[str, Any]:
        ctx = self.ctx
        summary = summarise(ctx.config, ctx.system, metrics, self.n_initial, state)
        ctx.run.write_summary(summary)
        return summary

    def _run(self, metrics: list[dict]) -> LearningResult:
        ctx = self.ctx
        records = ctx.run.load_checked_rollouts()
        first = self.learner.first_policy(ctx)
        metrics += self._sync_metrics(records, first)
        state = run_state(ctx.config, metrics)
        if state != "running":
            ctx.reporter.log(
                f"{ctx.run.path}: nothing to do, {RUN_STATES[state]} ({len(metrics)} real "
                f"rollouts); raise max_rollouts (--max-rollouts) to continue it"
            )
        while len(records) < min(self.n_initial, ctx.config.max_rollouts) and not self._done(
            metrics
        ):
            started = time.perf_counter()
            if first.runs_first:
                record = self._rollout(len(records), "initial", first.params, first.file)
            else:
                record = record_real_rollout(ctx, len(records), "random", None, "")
            records.append(record)
            metrics.append(self._metrics_line(record, time.perf_counter() - started, first.metrics))
            self._after_rollout(records, metrics)
        params = latest_policy_params(ctx.run, records, first.params)
        while not self._done(metrics):
            params, record, line = self._iteration(records, first, params)
            records.append(record)
            metrics.append(line)
            self._after_rollout(records, metrics)
        state = run_state(ctx.config, metrics)
        summary = self._write_summary(metrics, "stopped" if state == "running" else state)
        last = params if records and records[-1].kind != "random" else None
        return LearningResult(ctx.run.path, summary, ctx.policy, last)

    def _done(self, metrics: list[dict]) -> bool:
        if run_state(self.ctx.config, metrics) != "running":
            return True
        return self.should_stop is not None and bool(self.should_stop())

    def _iteration(self, records, first: FirstPolicy, params):
        ctx, reporter = self.ctx, self.ctx.reporter
        index = len(records)
        started = time.perf_counter()
        reporter.begin(f"rollout {index}: model learning")
        learned, inputs, targets = model_of(self.learner, ctx, first, records)
        reporter.update(f"GP training on {len(inputs)} points")
        gp = fit_dynamics_gp(ctx, inputs, targets, index, last_gp_optimum(ctx.run, records))
        gp_seconds = reporter.end()

        reporter.begin(f"rollout {index}: policy optimisation")
        improvement = self.learner.improve(ctx, learned, gp, params, index)
        best = improvement.result
        policy_seconds = reporter.end()
        policy_file = f"policies/policy_{index:03d}.npz"
        prediction = best.prediction
        ctx.run.save_arrays(
            policy_file,
            {
                **{k: np.asarray(v) for k, v in best.params._asdict().items()},
                "predicted_means": np.asarray(prediction.means),
                "predicted_covs": np.asarray(prediction.covs),
                "predicted_costs": np.asarray(prediction.costs),
                "predicted_J": np.asarray(best.J),
                **gp.arrays(),
                **learned.arrays,
                **improvement.arrays,
            },
        )
        record = self._rollout(index, "policy", best.params, policy_file)
        extra = {
            "predicted_J": best.J,
            **coverage_metrics(record, prediction.means, prediction.covs, gp.hyperparameters),
            "lbfgs_iterations": best.iterations,
            "lbfgs_restarts": best.restarts,
            "lbfgs_message": best.message,
            **gp.metrics(ctx.config.inducing_inputs),
            "seconds_gp": gp_seconds,
            "seconds_policy": policy_seconds,
            **learned.metrics,
            **improvement.metrics,
        }
        elapsed = time.perf_counter() - started
        line = self._metrics_line(record, elapsed - gp_seconds - policy_seconds, None, extra)
        if improvement.log:
            reporter.log(improvement.log)
        reporter.log(
            f"rollout {index}: predicted J = {best.J:.2f}, realised cost = "
            f"{line['realised_cost']:.2f}, success = {line['success']} "
            f"(GP {gp_seconds:.1f} s, policy {policy_seconds:.1f} s)"
        )
        return best.params, record, line

    def _rollout(self, index: int, kind: str, params, policy_file: str) -> RolloutRecord:
        """Rollout ``index`` of the RBF policy with parameters ``params``, recorded."""

        def act(state):
            return np.asarray(self._act(params, jnp.asarray(state, dtype=float)))

        return record_real_rollout(self.ctx, index, kind, act, policy_file)

    def _metrics_line(self, record, other_seconds, first_metrics=None, extra=None) -> dict:
        return metrics_line(self.ctx, record, self.n_initial, other_seconds, first_metrics, extra)

    def _after_rollout(self, records, metrics) -> None:
        ctx = self.ctx
        ctx.run.append_metrics(metrics[-1])
        self._write_summary(metrics, run_state(ctx.config, metrics))
        if ctx.config.plots:
            from simpilco.learners import plots

            plots.iteration_figure(ctx.run, ctx.system, records[-1])
            plots.learning_curve(ctx.run.path / "figures" / "learning_curve.png", metrics)

    def _sync_metrics(self, records: list[RolloutRecord], first: FirstPolicy) -> list[dict]:
        """Metric lines for the recorded rollouts; rebuilds any the crash lost."""
        metrics = self.ctx.run.load_metrics()[: len(records)]
        for record in records[len(metrics) :]:
            line = self._metrics_line(record, 0.0, first.metrics)
            line["rebuilt_after_crash"] = True
            metrics.append(line)
        self.ctx.run.rewrite_metrics(metrics)
        return metrics


def summarise(
    config: LearnerConfig,
    system: LearningSystem,
    metrics: list[dict],
    n_initial: int,
    state: str = "running",
) -> dict[str, Any]:
    """``summary.json``: the run's outcome, its ``state`` (:data:`RUN_STATES`) and where
    its time went (``n_initial`` rollouts precede the first learning iteration)."""
    first = next((m for m in metrics if m["success"]), None)
    gp = sum(m.get("seconds_gp", 0.0) for m in metrics)
    policy = sum(m.get("seconds_policy", 0.0) for m in metrics)
    other = sum(m.get("seconds_other", 0.0) for m in metrics)
    to_success = None if first is None else first["rollout"] + 1
    return {
        "learner": config.learner,
        "system": config.system,
        "seed": config.seed,
        "success": first is not None,
        "rollouts_to_success": to_success,
        "learning_iterations": None if to_success is None else max(0, to_success - n_initial),
        "rollouts": len(metrics),
        "successes": sum(bool(m["success"]) for m in metrics),
        "failed_rollouts": sum(bool(m["failed"]) for m in metrics),
        "interaction_seconds": sum(m["interaction_seconds"] for m in metrics),
        "wall_seconds": gp + policy + other,
        "gp_seconds": gp,
        "policy_seconds": policy,
        "other_seconds": other,
        "final_cost": metrics[-1]["realised_cost"] if metrics else None,
        "max_rollouts": config.max_rollouts,
        "horizon": system.horizon,
        "dt": system.dt,
        "state": state,
        "time_unit": system.time_unit,
    }


def learning_context(
    run: RunDirectory, system: LearningSystem, reporter: Reporter
) -> LearningContext:
    """The fixed parts of the run ``run`` of ``system``: its policy's shape and its cost."""
    policy = RBFPolicy.for_system(system, run_centres(run, system))
    cost = SaturatingCost.from_spec(system.cost)
    return LearningContext(run, run.config, system, reporter, policy, cost)


def run_learning(
    run: RunDirectory, system: LearningSystem, reporter: Reporter, should_stop=None
) -> LearningResult:
    """Run (or continue) the learning loop of ``run``.

    ``should_stop``, if given, is called before each real rollout; when it
    returns true the run stops there (between iterations, every record
    complete) and can be continued later with ``resume``. The benchmark
    suite's per-run wall-clock budget uses it.
    """
    ctx = learning_context(run, system, reporter)
    with CompileWatch(reporter):
        return _Loop(ctx, strategy(run.config.learner), should_stop).run()
