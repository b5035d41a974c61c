"""``difference``: the thesis method (ch. 3, "Policy Search with Approximate Model").

CMA-ES finds ``pi_initial`` on the simplified model alone
(:mod:`~simpilco.learners.strategies.cma_first`); its simplified-model trajectory is the
fixed reference ``(x^A, u^A)``; ``pi_initial`` runs on the real system; then
the ``pilco`` loop with the GP on the difference data (thesis eq. 3.4)

.. math::  s_t = x^R_t - x^A_t, \\quad u^D_t = u^R_t - u^A_t, \\qquad
           \\text{inputs } (s_t, u^D_t), \\ \\text{targets } s_{t+1} - s_t,

and the policy evaluated on the predicted real state ``x^A_t + s_t``
(:class:`~simpilco.learners.frame.ModelFrame`).
"""

from __future__ import annotations

from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.frame import ModelFrame
from simpilco.learners.model_fit import FittedGP
from simpilco.learners.policy_search import lbfgs_search
from simpilco.learners.strategies.cma_first import cma_first_policy
from simpilco.learners.strategies.protocol import FirstPolicy, Improvement, LearnedModel

__all__ = ["Difference"]


class Difference:
    """The thesis method: CMA-ES start, a GP on the difference from its reference."""

    name = "difference"
    first_stage = "CMA-ES on the simplified model"
    models_the_reference = True

    def initial_rollouts(self, config: LearnerConfig) -> int:
        return 1

    def default_centres(self, system) -> int:
        """20 centres: with 100, ``cartpole-band/k25`` succeeded in 0 of 2 seeds, as with 20."""
        return 20

    def first_policy(self, ctx: LearningContext) -> FirstPolicy:
        """CMA-ES on the simplified model, refined under the linearised propagation."""
        return cma_first_policy(ctx, ctx.config.options.cma, "linearise")

    def learn_model(self, ctx: LearningContext, first: FirstPolicy, trajectories) -> LearnedModel:
        system = ctx.system
        states, controls = first.reference
        frame = ModelFrame.difference(
            states,
            controls,
            system.init_mean,
            system.init_cov,
            reference_inputs=ctx.config.options.reference_inputs,
        )
        return LearnedModel(frame, system)

    def improve(self, ctx, learned: LearnedModel, gp: FittedGP, start, index: int) -> Improvement:
        return Improvement(lbfgs_search(ctx, learned.model, gp.dynamics, start, index))
