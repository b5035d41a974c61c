"""``residual`` (beyond the thesis): the simplified model plus a GP on its one-step errors.

The same first policy as ``difference``; then the ``pilco`` loop on the
model ``x_{t+1} = f_W(x_t, u_t) + g(x_t, u_t)``: ``f_W`` the simplified model
with a force fitted to the real data (:mod:`~simpilco.learners.correction`;
``correction = "parameters"``, and ``"auto"``, the default, where the data call for it:
with the model's masses and lengths refitted too,
:mod:`~simpilco.learners.correction_choice`; ``"none"``: ``f`` itself),
``g`` a GP on the residuals ``x_{t+1} - f_W(x_t, u_t)`` of every real transition, as a
function of the absolute state and control (:class:`~simpilco.learners.residual.ResidualFrame`).
With ``noisy_observations`` the policy in the prediction acts, as the real one
does, on a measured state: the latent state plus the observation noise the
trained GP implies (:func:`~simpilco.learners.model_fit.observation_noise`).
Each iteration improves the policy by L-BFGS from the previous one and, with
``replan``, by a new search on the corrected model (:mod:`~simpilco.learners.replan`).

With ``replan``, the first learned iteration offers the first policy to the choice as it is
(``warm_from_first = false``, the default): refined by L-BFGS on the learned model, it was
chosen in none of 50 first learned iterations of band cart-pole runs, where its L-BFGS was a
median of 15 % of the iteration's search (``docs/notes/iteration-cost.md``, section 10).
Later iterations refine the previous policy, which was learned.
"""

from __future__ import annotations

import time
from dataclasses import replace

from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.correction import CorrectedSystem, scale_names
from simpilco.learners.correction_choice import fit_chosen_correction
from simpilco.learners.model_fit import FittedGP, observation_noise
from simpilco.learners.policy_search import evaluate, lbfgs_search
from simpilco.learners.replan import WARM_PART, replan
from simpilco.learners.residual import ResidualFrame
from simpilco.learners.strategies.cma_first import cma_first_policy
from simpilco.learners.strategies.protocol import FirstPolicy, Improvement, LearnedModel

__all__ = ["Residual"]


class Residual:
    """The residual model: CMA-ES start, a fitted force, a GP on what it leaves, replanning."""

    name = "residual"
    first_stage = "CMA-ES on the simplified model"

    def models_the_reference(self, config: LearnerConfig) -> bool:
        return False

    def initial_rollouts(self, config: LearnerConfig) -> int:
        return 1

    def default_centres(self, system) -> int:
        """PILCO's 100 centres on a cart-pole, 20 otherwise: on ``cartpole-band/k25``
        (seeds 0, 1) 2 of 2 succeeded with 100, 1 of 2 with 20."""
        return 100 if system.state_dim == 4 else 20

    def check(self, config: LearnerConfig, system) -> None:
        """``correction = "parameters"`` needs a system that names its masses and lengths
        (``"auto"`` fits the force alone on one that does not)."""
        if config.options.correction == "parameters":
            scale_names(system)

    def first_policy(self, ctx: LearningContext) -> FirstPolicy:
        """CMA-ES on the simplified model, refined under the residual model's propagation."""
        options = ctx.config.options
        return cma_first_policy(ctx, options.cma, options.residual_moments)

    def learn_model(self, ctx: LearningContext, first: FirstPolicy, records) -> LearnedModel:
        options = ctx.config.options
        if options.correction == "none":
            return LearnedModel(
                ResidualFrame.for_system(ctx.system, options.residual_moments), ctx.system
            )
        correction, choice = fit_chosen_correction(
            ctx.system, [r.trajectory for r in records], options.correction, options.held_force
        )
        corrected = CorrectedSystem(
            ctx.system, correction.weights, options.held_force, correction.log_scales
        )
        return LearnedModel(
            ResidualFrame.for_system(corrected, options.residual_moments),
            corrected,
            arrays={
                "correction_weights": correction.weights,
                "correction_log_scales": correction.log_scales,
            },
            metrics={"correction": correction._asdict(), "correction_choice": choice._asdict()},
        )

    def improve(self, ctx, learned: LearnedModel, gp: FittedGP, start, index: int) -> Improvement:
        clock = time.perf_counter()
        options = ctx.config.options
        if options.noisy_observations:
            noise = observation_noise(gp.hyperparameters)
            learned = replace(learned, model=replace(learned.model, observation_noise=noise))
        replanning = options.correction != "none" and options.replan
        first_learned = index == self.initial_rollouts(ctx.config)
        if replanning and first_learned and not options.warm_from_first:
            warm = evaluate(ctx, learned.model, gp.dynamics, start)
            warm_name = "the first policy"
        else:
            ctx.reporter.update(WARM_PART)
            warm = lbfgs_search(ctx, learned.model, gp.dynamics, start, index)
            warm_name = WARM_PART
        if not replanning:
            return Improvement(warm)
        warm_seconds = time.perf_counter() - clock
        replanned = replan(ctx, learned, gp.dynamics, warm, index)
        record = replanned.record | {"seconds_lbfgs_warm": warm_seconds}
        log = (
            f"rollout {index}: CMA-ES on the corrected model then L-BFGS: J = "
            f"{record['J_replan']:.2f}; {warm_name}: J = {record['J_warm']:.2f}; ran the "
            f"{record['chosen']} one"
        )
        candidates = replanned.candidates
        arrays = {} if candidates is None else {"candidate_params": candidates}
        return Improvement(replanned.result, {"replan": record}, log, arrays)
