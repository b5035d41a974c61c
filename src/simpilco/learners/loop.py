"""The learning loop shared by ``pilco``, ``difference`` and ``residual``.

``pilco`` (Deisenroth & Rasmussen 2011): ``initial_rollouts`` rollouts with
random controls, then repeat: fit the GP to all data, optimise the RBF
policy by L-BFGS on ``J(theta)``, run it on the real system.

``difference`` (thesis ch. 3, Algorithm "Policy Search with Approximate
Model"): CMA-ES finds ``pi_initial`` on the simplified model alone
(deterministic rollouts from the initial-state mean, a population per
jitted, vmapped call); its simplified-model trajectory is the fixed
reference ``(x^A, u^A)``; ``pi_initial`` runs on the real system; then the
same loop as ``pilco`` with the GP on difference data
(:class:`~simpilco.learners.frame.ModelFrame`).

``residual`` (beyond the thesis): the same ``pi_initial``, then the same
loop with the GP on the residuals of the real data against the simplified
model's one-step prediction, and ``J`` from the simplified model plus that
GP (:class:`~simpilco.learners.residual.ResidualFrame`). By default each
iteration first fits a force on the actuated coordinates to the data
(:mod:`~simpilco.learners.correction`), trains the GP on what the corrected
model leaves, and searches twice: L-BFGS from the previous policy, and
CMA-ES on the corrected model (refined by continuation, then the same
L-BFGS). Of those two, the CMA-ES policy and the stages of its
continuation, the one with the lowest cost over sampled rollouts of the
corrected model plus the GP's mean is run (``replan_select = "sampled"``;
``"predicted"``: the lower predicted ``J`` of the two L-BFGS results).

Every real rollout is written to the run directory before anything else
happens with it. Each random choice is seeded from ``(seed, rollout
index, purpose)``, so a resumed run continues exactly as an uninterrupted
one would.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from simpilco.engine import (
    GPHyperparameters,
    RBFParams,
    RBFPolicy,
    SaturatingCost,
    fit_gp,
    fitc_negative_log_likelihood,
    fitc_posterior,
    make_data,
    noise_variance,
    select_inducing_inputs,
)
from simpilco.learners.config import LearnerConfig
from simpilco.learners.correction import CorrectedSystem, fit_correction
from simpilco.learners.frame import ModelFrame
from simpilco.learners.initial_policy import (
    CONTINUATION_SCALES,
    anchored_cma,
    plain_cma,
    refine_by_continuation,
    refine_under_propagation,
    sampled_costs,
)
from simpilco.learners.optimisers import lbfgs
from simpilco.learners.progress import Reporter
from simpilco.learners.residual import ResidualFrame, with_gp_mean
from simpilco.runs import RolloutRecord, RunDirectory
from simpilco.systems import System

__all__ = [
    "LearningResult",
    "run_learning",
    "summarise",
    "default_centres",
    "default_policy_iterations",
    "resolve_defaults",
    "run_centres",
    "gp_padding",
]

_PURPOSES = {
    "rollout": 1,
    "random-controls": 2,
    "policy-init": 3,
    "gp": 4,
    "lbfgs": 5,
    "cma": 6,
    "refine": 7,
    "sampled": 8,
}

SAMPLED_STARTS = 100
"""Initial states of the sampled rollouts that ``replan_select = "sampled"`` scores with."""


def _seed(seed: int, index: int, purpose: str) -> int:
    return int(np.random.SeedSequence([seed, index, _PURPOSES[purpose]]).generate_state(1)[0])


def default_centres(system: System, learner: str = "pilco") -> int:
    """RBF sizes: PILCO's 100 centres (``settings_cp.m``) for ``pilco`` and
    ``residual`` on a cart-pole, 20 otherwise.

    Measured on cart-poles: ``pilco`` on ``cartpole`` succeeded in 5 of 5
    seeds with 100 centres and 2 of 5 with 10; ``residual`` on
    ``cartpole-band/k25`` (seeds 0, 1) in 2 of 2 after 9 rollouts with 100
    and 1 of 2 with 20. ``difference`` keeps 20: with 100 it succeeded
    there in 0 of 2 as well (session 5).
    The anchored CMA-ES of ``difference`` and ``residual`` fits half of the
    centres to the goal LQR and searches the rest
    (:mod:`simpilco.learners.initial_policy`).
    """
    if learner in ("pilco", "residual") and system.state_dim == 4:
        return 100
    return 20


def default_policy_iterations(system: System) -> int:
    """L-BFGS iterations per policy optimisation: PILCO's 150 line searches
    for a cart-pole (``settings_cp.m``, ``opt.length``), 100 otherwise."""
    return 150 if system.state_dim == 4 else 100


def resolve_defaults(config: LearnerConfig, system: System) -> LearnerConfig:
    """``config`` with the 0-means-default fields (``n_centres``,
    ``policy_iterations``) replaced by the values they stand for, so that a
    run directory records what ran even if the defaults change later."""
    return dataclasses.replace(
        config,
        n_centres=config.n_centres or default_centres(system, config.learner),
        policy_iterations=config.policy_iterations or default_policy_iterations(system),
    )


def run_centres(run: RunDirectory, system: System) -> int:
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
    return default_centres(system, config.learner)


def gp_padding(n: int, horizon: int) -> int:
    """Training-set size the GP is padded to, so jitted code is rarely recompiled.

    Rounds ``n`` up to a multiple of ``horizon * ceil(r / 8)`` where ``r`` is
    the number of rollouts' worth of data: a recompilation per rollout for
    the first eight, then every second, and so on; padding never exceeds
    about one eighth of the data.
    """
    rollouts = -(-n // horizon)
    quantum = horizon * (-(-rollouts // 8))
    return -(-n // quantum) * quantum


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


class _Learner:
    def __init__(self, run: RunDirectory, system: System, reporter: Reporter, should_stop=None):
        self.run = run
        self.should_stop = should_stop
        self.config: LearnerConfig = run.config
        self.system = system
        self.reporter = reporter
        self.angles = tuple(system.angle_indices)
        n_centres = run_centres(run, system)
        self.policy = RBFPolicy.for_system(system, n_centres)
        self.cost = SaturatingCost.from_spec(system.cost)
        self._act = jax.jit(self.policy.__call__)
        self._template = self.policy.init_params(0, system.init_mean, system.init_cov)
        _, self._unravel = ravel_pytree(self._template)

    # ---- the loop ---------------------------------------------------------------
    def run_all(self) -> LearningResult:
        records = self.run.load_rollouts()
        metrics = self._sync_metrics(records)
        frame, initial_params = self._frame_and_initial_policy()
        n_initial = self.config.initial_rollouts if self.config.learner == "pilco" else 1
        while len(records) < min(n_initial, self.config.max_rollouts) and not self._done(metrics):
            started = time.perf_counter()
            if self.config.learner == "pilco":
                record = self._rollout(len(records), "random", None, "")
            else:
                record = self._rollout(len(records), "initial", initial_params, "reference.npz")
            records.append(record)
            line = self._metrics_line(record, started, {})
            metrics.append(line)
            self._after_rollout(records, metrics)
        params = self._latest_params(records, initial_params)
        while not self._done(metrics):
            params, record, line = self._iteration(records, frame, params, self._last_gp(records))
            records.append(record)
            metrics.append(line)
            self._after_rollout(records, metrics)
        summary = summarise(self.config, self.system, metrics)
        self.run.write_summary(summary)
        last = params if records and records[-1].kind != "random" else None
        return LearningResult(self.run.path, summary, self.policy, last)

    def _done(self, metrics: list[dict]) -> bool:
        if len(metrics) >= self.config.max_rollouts:
            return True
        if self.should_stop is not None and self.should_stop():
            return True
        first = next((m["rollout"] for m in metrics if m["success"]), None)
        return first is not None and len(metrics) >= first + 1 + self.config.confirm_rollouts

    def _iteration(self, records, frame: ModelFrame | ResidualFrame, params, previous_gp):
        index = len(records)
        started = time.perf_counter()
        usable = [(r.states, r.controls) for r in records if not r.failed]
        if not usable:
            raise RuntimeError("every recorded rollout failed; nothing to train the GP on")
        self.reporter.begin(f"rollout {index}: model learning")
        correction, model_system = None, self.system
        if self.config.learner == "residual" and self.config.correction == "force":
            held = self.config.held_force
            correction = fit_correction(self.system, usable, held=held)
            model_system = CorrectedSystem(self.system, correction.weights, held)
            frame = ResidualFrame.for_system(model_system, self.config.residual_moments)
        inputs, targets = frame.training_data(usable, self.angles)
        self.reporter.update(f"GP training on {len(inputs)} points")
        # The first fit tries PILCO's default start and gp_restarts random
        # ones; later fits start from the previous optimum and the default.
        pad_to = gp_padding(len(inputs), self.system.horizon)
        gp = fit_gp(
            inputs,
            targets,
            restarts=self.config.gp_restarts if previous_gp is None else 0,
            seed=_seed(self.config.seed, index, "gp"),
            max_iter=self.config.gp_iterations,
            pad_to=pad_to,
            start=previous_gp,
        )
        dynamics, inducing = gp.posterior, None
        n_inducing = self.config.inducing_inputs
        if 0 < n_inducing < len(inputs):
            # The full GP's hyperparameters, FITC on inducing inputs spread over
            # the data. They are not fitted to the FITC likelihood as in PILCO's
            # train.m: on a cart-pole that raised the predicted J of a policy
            # from 14.0 (exact GP) to 22-25 (docs/notes/sparse-gp.md).
            data = make_data(inputs, targets, pad_to)
            inducing = select_inducing_inputs(inputs, n_inducing, gp.hyperparameters)
            dynamics = fitc_posterior(data, gp.hyperparameters, inducing)
        gp_seconds = self.reporter.end()

        self.reporter.begin(f"rollout {index}: policy optimisation")
        clock = time.perf_counter()
        best, opt = self._optimise(frame, dynamics, params, index)
        replan = {}
        if correction is not None and self.config.replan:
            warm_seconds = time.perf_counter() - clock
            best, replan = self._replan(frame, dynamics, model_system, index, best)
            replan["seconds_lbfgs_warm"] = warm_seconds
        params = self._unravel(jnp.asarray(best["flat"]))
        prediction = best["prediction"]
        policy_seconds = self.reporter.end()
        policy_file = f"policies/policy_{index:03d}.npz"
        self.run.save_arrays(
            policy_file,
            {
                **{k: np.asarray(v) for k, v in params._asdict().items()},
                "predicted_means": np.asarray(prediction.means),
                "predicted_covs": np.asarray(prediction.covs),
                "predicted_costs": np.asarray(prediction.costs),
                "predicted_J": np.asarray(best["J"]),
                **{"gp_" + k: np.asarray(v) for k, v in gp.hyperparameters._asdict().items()},
                **({} if inducing is None else {"gp_inducing": np.asarray(inducing)}),
                **({} if correction is None else {"correction_weights": correction.weights}),
            },
        )
        record = self._rollout(index, "policy", params, policy_file)
        hyper = gp.hyperparameters
        extra = {
            "predicted_J": best["J"],
            "lbfgs_iterations": opt.iterations,
            "lbfgs_restarts": opt.restarts,
            "lbfgs_message": opt.message,
            "n_train": int(len(inputs)),
            "gp": {
                "lengthscales": np.exp(np.asarray(hyper.log_lengthscales)),
                "signal_std": np.exp(np.asarray(hyper.log_signal_std)),
                "noise_std": np.sqrt(np.asarray(noise_variance(hyper))),
                "log_likelihood": gp.log_likelihood,
            },
            "seconds_gp": gp_seconds,
            "seconds_policy": policy_seconds,
        }
        if correction is not None:
            extra["correction"] = correction._asdict()
        if replan:
            extra["replan"] = replan
        if inducing is not None:
            extra["sparse_gp"] = {
                "inducing_inputs": n_inducing,
                "negative_log_likelihood": np.asarray(
                    fitc_negative_log_likelihood(data, gp.hyperparameters, inducing)
                ),
            }
        line = self._metrics_line(record, started, extra)
        if replan:
            self.reporter.log(
                f"rollout {index}: CMA-ES on the corrected model then L-BFGS: J = "
                f"{replan['J_replan']:.2f}; L-BFGS from the previous policy: J = "
                f"{replan['J_warm']:.2f}; ran the {replan['chosen']} one"
            )
        self.reporter.log(
            f"rollout {index}: predicted J = {best['J']:.2f}, realised cost = "
            f"{line['realised_cost']:.2f}, success = {line['success']} "
            f"(GP {gp_seconds:.1f} s, policy {policy_seconds:.1f} s)"
        )
        return params, record, line

    # ---- pieces -----------------------------------------------------------------------
    def _optimise(self, frame, dynamics, params, index: int) -> tuple[dict, Any]:
        """L-BFGS on ``J`` from ``params``: the lowest ``J`` evaluated, its point and prediction.

        That is L-BFGS's own result, or a trial point of its line search
        that was lower still.
        """
        best = {}

        def value_and_grad(flat):
            (J, prediction), g = frame.return_grad_and_prediction(
                self.policy, self._unravel(jnp.asarray(flat)), dynamics, self.cost, self.angles
            )
            J = float(J)
            if np.isfinite(J) and J < best.get("J", np.inf):
                best.update(J=J, flat=np.asarray(flat), prediction=prediction)
            return J, np.asarray(ravel_pytree(g)[0])

        flat0, _ = ravel_pytree(params)
        opt = lbfgs(
            value_and_grad,
            np.asarray(flat0),
            max_iterations=self.config.policy_iterations or default_policy_iterations(self.system),
            restarts=self.config.policy_restarts,
            seed=_seed(self.config.seed, index, "lbfgs"),
            callback=lambda it, J: self.reporter.update(f"iteration {it}, J = {J:.3f}"),
        )
        if "flat" not in best:
            raise RuntimeError("policy optimisation found no finite expected return")
        return best, opt

    def _frame_and_initial_policy(self) -> tuple[ModelFrame | ResidualFrame, RBFParams]:
        system = self.system
        if self.config.learner == "pilco":
            frame = ModelFrame.real_state(
                system.horizon, system.init_mean, system.init_cov, system.control_dim
            )
            seed = _seed(self.config.seed, 0, "policy-init")
            return frame, self.policy.init_params(seed, system.init_mean, system.init_cov)
        stored = self.run.load_arrays("reference.npz")
        if stored is None:
            stored = self._cma_initial_policy()
            self.run.save_arrays("reference.npz", stored)
        if self.config.learner == "residual":
            frame = ResidualFrame.for_system(system, self.config.residual_moments)
        else:
            frame = ModelFrame.difference(
                stored["states"],
                stored["controls"],
                system.init_mean,
                system.init_cov,
                reference_inputs=self.config.reference_inputs,
            )
        return frame, self._unravel(jnp.asarray(stored["theta"]))

    def _cma_search(self, system, index: int):
        """CMA-ES (sec. 3.3.1) on ``system``'s simplified model, anchored when it has a goal."""
        config = self.config
        options = dict(
            seed=_seed(config.seed, index, "cma"),
            sigma=config.cma_sigma,
            popsize=config.cma_popsize,
            generations=config.cma_generations,
            callback=lambda g, f: self.reporter.update(f"generation {g}, best cost {f:.3f}"),
        )
        if config.cma_anchor and getattr(system, "goal_state", None) is not None:
            return anchored_cma(system, self.policy, **options)
        seed = _seed(config.seed, 0, "policy-init")
        start = self.policy.init_params(seed, system.init_mean, system.init_cov)
        return plain_cma(system, self.policy, start, **options)

    def _replan(self, frame, dynamics, model_system, index: int, warm: dict) -> tuple[dict, dict]:
        """CMA-ES on the corrected model, refined, then L-BFGS; the better of it and ``warm``.

        Returns the chosen :meth:`_optimise` result and the metrics of the
        comparison; with ``replan_select = "sampled"`` they include the
        seconds of each part of the search (``cma_seconds``,
        ``seconds_continuation``, ``seconds_lbfgs_replan``, ``seconds_sampled``;
        :meth:`_iteration` adds ``seconds_lbfgs_warm``).
        """
        # A new search on the corrected model: after the first rollout it
        # swung up the band cart-pole where L-BFGS from the previous policy
        # stayed at J = 36 of 40 (docs/notes/residual-correction.md). As for
        # the first policy, the CMA-ES result is first refined under the
        # propagation of the corrected model alone: L-BFGS on the model with
        # the GP, started from the raw CMA-ES policy, stayed at J = 32.
        self.reporter.update("CMA-ES on the corrected model")
        found = self._cma_search(model_system, index)
        record = {
            "cma_cost": found.cost,
            "cma_generations": found.generations,
            "cma_seconds": found.seconds,
        }
        if self.config.replan_select == "sampled":
            return self._replan_sampled(frame, dynamics, model_system, index, warm, found, record)
        if self.config.cma_refine_iterations > 0:
            refined = self._refine(model_system, found, index)
            found = refined.policy
            # J of the corrected model without the GP, before and after: where
            # a swing-up of the deterministic search is lost (k = 50: cost 4.6
            # deterministic, J = 35.6 after L-BFGS with the GP).
            record |= {"refine_J_before": refined.J_before, "refine_J_after": refined.J_after}
        self.reporter.update("L-BFGS from the CMA-ES policy")
        searched, _ = self._optimise(frame, dynamics, self._unravel(found.theta), index)
        chosen = "replan" if searched["J"] < warm["J"] else "warm"
        record |= {"J_warm": warm["J"], "J_replan": searched["J"], "chosen": chosen}
        return (searched if chosen == "replan" else warm), record

    def _replan_sampled(self, frame, dynamics, model_system, index, warm, found, record):
        """:meth:`_replan` with ``replan_select = "sampled"`` (:class:`LearnerConfig`).

        The Gaussian propagation cannot tell these candidates apart on
        ``cartpole-band/k50``: it puts a CMA-ES swing-up at J = 38 of 40
        where its sampled rollouts cost 17, and the plain refinement lost the
        swing-up (docs/notes/residual-correction.md, "Where the k = 50
        swing-up is lost"). Sampled rollouts of the learned model, the
        corrected simplified model plus the GP's mean, score them instead.
        """
        config = self.config
        clock = time.perf_counter()
        self.reporter.update("refining the CMA-ES policy by continuation")
        stages = refine_by_continuation(
            model_system,
            self.policy,
            found.theta,
            iterations=max(config.cma_refine_iterations // 2, 1),
            method=config.residual_moments,
            seed=_seed(config.seed, index, "refine"),
            callback=lambda it, J: self.reporter.update(f"iteration {it}, J = {J:.3f}"),
        )
        record["seconds_continuation"] = time.perf_counter() - clock
        clock = time.perf_counter()
        self.reporter.update("L-BFGS from the continued policy")
        searched, _ = self._optimise(frame, dynamics, self._unravel(jnp.asarray(stages[-1])), index)
        record["seconds_lbfgs_replan"] = time.perf_counter() - clock
        clock = time.perf_counter()
        names = ["cma", *(f"continuation_{s:g}" for s in CONTINUATION_SCALES), "replan", "warm"]
        flats = np.stack([found.theta, *stages, searched["flat"], warm["flat"]])
        rng = np.random.default_rng(_seed(config.seed, index, "sampled"))
        starts = self.system.sample_initial_states(rng, SAMPLED_STARTS)
        model = with_gp_mean(model_system.simplified_step, dynamics, self.angles)
        costs = sampled_costs(model, self.system, self.policy, flats, starts)
        record["seconds_sampled"] = time.perf_counter() - clock
        best = int(np.argmin(costs))
        chosen = names[best]
        if chosen == "replan":
            result = searched
        elif chosen == "warm":
            result = warm
        else:
            params = self._unravel(jnp.asarray(flats[best]))
            (J, prediction), _ = frame.return_grad_and_prediction(
                self.policy, params, dynamics, self.cost, self.angles
            )
            result = {"J": float(J), "flat": flats[best], "prediction": prediction}
        record |= {
            "J_warm": warm["J"],
            "J_replan": searched["J"],
            "J_chosen": result["J"],
            "chosen": chosen,
            "sampled_costs": dict(zip(names, (float(c) for c in costs), strict=True)),
        }
        return result, record

    def _refine(self, system, found, index: int):
        """:func:`refine_under_propagation` of a CMA-ES result on ``system``'s simplified model."""
        config = self.config
        return refine_under_propagation(
            system,
            self.policy,
            found,
            iterations=config.cma_refine_iterations,
            method=config.residual_moments if config.learner == "residual" else "linearise",
            seed=_seed(config.seed, index, "refine"),
            callback=lambda it, J: self.reporter.update(f"iteration {it}, J = {J:.3f}"),
        )

    def _cma_initial_policy(self) -> dict[str, np.ndarray]:
        """The first policy: :meth:`_cma_search` on the simplified model, then refined."""
        config, system = self.config, self.system
        anchored = config.cma_anchor and getattr(system, "goal_state", None) is not None
        kind = "anchored" if anchored else "plain"
        self.reporter.begin(f"CMA-ES on the simplified model ({kind})")
        found = self._cma_search(system, 0)
        self.reporter.end()
        self.reporter.log(
            f"CMA-ES: simplified-model cost {found.cost:.2f} after {found.generations} "
            f"generations in {found.runs} run(s) ({found.seconds:.1f} s)"
        )
        refinement = {}
        if config.cma_refine_iterations > 0:
            self.reporter.begin("refining the CMA-ES policy under the propagation")
            refined = self._refine(system, found, 0)
            self.reporter.end()
            self.reporter.log(
                f"refinement: expected simplified-model cost {refined.J_before:.2f} -> "
                f"{refined.J_after:.2f} in {refined.iterations} L-BFGS iterations "
                f"({refined.seconds:.1f} s)"
            )
            found = refined.policy
            refinement = {
                "refine_J_before": np.asarray(refined.J_before),
                "refine_J_after": np.asarray(refined.J_after),
                "refine_iterations": np.asarray(refined.iterations),
            }
        return {
            **refinement,
            "states": found.states,
            "controls": found.controls,
            "theta": found.theta,
            "cma_cost": np.asarray(found.cost),
            "cma_generations": np.asarray(found.generations),
            "cma_evaluations": np.asarray(found.evaluations),
            "cma_seconds": np.asarray(found.seconds),
        }

    def _rollout(self, index: int, kind: str, params, policy_file: str) -> RolloutRecord:
        seed = _seed(self.config.seed, index, "rollout")
        if params is None:
            rng = np.random.default_rng(_seed(self.config.seed, index, "random-controls"))
            u_max, F = self.system.u_max, self.system.control_dim

            def act(_state):
                return rng.uniform(-u_max, u_max, F)
        else:

            def act(state):
                return np.asarray(self._act(params, jnp.asarray(state, dtype=float)))

        self.reporter.begin(f"rollout {index}: running on the real system")
        rollout = self.system.real_rollout(act, seed=seed)
        self.reporter.end()
        failed = not self.system.in_bounds(rollout.states)
        record = RolloutRecord(
            index,
            np.asarray(rollout.states),
            np.asarray(rollout.controls),
            np.asarray(rollout.times),
            kind,
            policy_file,
            failed,
            seed,
        )
        path = self.run.save_rollout(record)
        if failed:
            warnings.warn(
                f"rollout {index} left the physical bounds or is not finite; kept in {path} "
                f"but excluded from GP training",
                RuntimeWarning,
                stacklevel=2,
            )
        return record

    def _metrics_line(self, record: RolloutRecord, started: float, extra: dict) -> dict:
        per_step = self.system.cost_of(record.states)
        line = {
            "rollout": record.index,
            "iteration": self._iteration_number(record.index),
            "kind": record.kind,
            "seed": record.seed,
            "failed": record.failed,
            "success": (not record.failed) and self.system.is_success(record.to_rollout()),
            "realised_cost": float(np.nansum(per_step[1:])),
            "interaction_seconds": float(record.times[-1] - record.times[0]),
        }
        line.update(extra)
        if record.kind == "initial":
            ref = self.run.load_arrays("reference.npz")
            line["cma_generations"] = int(ref["cma_generations"])
            line["cma_cost"] = float(ref["cma_cost"])
            for key in ("refine_J_before", "refine_J_after", "refine_iterations"):
                if key in ref:  # absent in runs made without the refinement
                    line[key] = ref[key].item()
            line["seconds_policy"] = float(ref["cma_seconds"])
        elapsed = time.perf_counter() - started
        line.setdefault("seconds_gp", 0.0)
        line.setdefault("seconds_policy", 0.0)
        line["seconds_other"] = max(0.0, elapsed - line["seconds_gp"] - line["seconds_policy"])
        if record.kind == "initial":
            line["seconds_other"] = elapsed
        return line

    def _iteration_number(self, index: int) -> int:
        n_initial = self.config.initial_rollouts if self.config.learner == "pilco" else 1
        return max(0, index - n_initial + 1)

    def _after_rollout(self, records, metrics) -> None:
        self.run.append_metrics(metrics[-1])
        self.run.write_summary(summarise(self.config, self.system, metrics))
        if self.config.plots:
            from simpilco.learners import plots

            plots.iteration_figure(self.run, self.system, records[-1])
            plots.learning_curve(self.run.path / "figures" / "learning_curve.png", metrics)

    def _sync_metrics(self, records: list[RolloutRecord]) -> list[dict]:
        """Metric lines for the recorded rollouts; rebuilds any the crash lost."""
        metrics = self.run.load_metrics()[: len(records)]
        for record in records[len(metrics) :]:
            line = self._metrics_line(record, time.perf_counter(), {})
            line["rebuilt_after_crash"] = True
            metrics.append(line)
        self.run.rewrite_metrics(metrics)
        return metrics

    def _last_gp(self, records) -> GPHyperparameters | None:
        """The GP optimum of the last policy, saved with it before it ran."""
        for record in reversed(records):
            if record.kind == "policy":
                stored = self.run.load_arrays(record.policy_file)
                names = ["gp_" + f for f in GPHyperparameters._fields]
                if not all(name in stored for name in names):  # written before they were kept
                    return None
                return GPHyperparameters(*(jnp.asarray(stored[name]) for name in names))
        return None

    def _latest_params(self, records, initial_params):
        for record in reversed(records):
            if record.kind == "policy":
                stored = self.run.load_arrays(record.policy_file)
                return RBFParams(*(jnp.asarray(stored[name]) for name in RBFParams._fields))
        return initial_params


def summarise(config: LearnerConfig, system: System, metrics: list[dict]) -> dict[str, Any]:
    """``summary.json``: the run's outcome and where its time went."""
    first = next((m for m in metrics if m["success"]), None)
    gp = sum(m.get("seconds_gp", 0.0) for m in metrics)
    policy = sum(m.get("seconds_policy", 0.0) for m in metrics)
    other = sum(m.get("seconds_other", 0.0) for m in metrics)
    n_initial = config.initial_rollouts if config.learner == "pilco" else 1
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
    }


def run_learning(
    run: RunDirectory, system: System, reporter: Reporter, should_stop=None
) -> LearningResult:
    """Run (or continue) the learning loop of ``run``.

    ``should_stop``, if given, is called before each real rollout; when it
    returns true the run stops there (between iterations, every record
    complete) and can be continued later with ``resume``. The benchmark
    suite's per-run wall-clock budget uses it.
    """
    return _Learner(run, system, reporter, should_stop).run_all()
