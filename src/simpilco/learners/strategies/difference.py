"""``difference``: the thesis method (ch. 3, "Policy Search with Approximate Model").

CMA-ES finds ``pi_initial`` on the simplified model alone
(:mod:`~simpilco.learners.strategies.cma_first`); its simplified-model trajectory is the
fixed reference ``(x^A, u^A)``; ``pi_initial`` runs on the real system; then
the ``pilco`` loop with the GP on the difference data (thesis eq. 3.4)

.. math::  s_t = x^R_t - x^A_t, \\quad u^D_t = u^R_t - u^A_t, \\qquad
           \\text{inputs } (s_t, u^D_t), \\ \\text{targets } s_{t+1} - s_t,

and the policy evaluated on the predicted real state ``x^A_t + s_t``
(:class:`~simpilco.learners.frame.ModelFrame`). With ``rebase_reference``
the reference is instead each policy's own simplified rollout
(:class:`~simpilco.learners.frame.RebasedFrame`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from simpilco.engine import Gaussian, simplified_model
from simpilco.engine.rebased import policy_reference
from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.frame import ModelFrame, RebasedFrame
from simpilco.learners.model_fit import FittedGP
from simpilco.learners.policy_search import lbfgs_search
from simpilco.learners.recording import stored_policy_params
from simpilco.learners.strategies.cma_first import cma_first_policy
from simpilco.learners.strategies.protocol import FirstPolicy, Improvement, LearnedModel

__all__ = ["Difference"]


class Difference:
    """The thesis method: CMA-ES start, a GP on the difference from its reference."""

    name = "difference"
    first_stage = "CMA-ES on the simplified model"

    def models_the_reference(self, config: LearnerConfig) -> bool:
        """Yes, unless each policy is evaluated on its own reference (``rebase_reference``)."""
        return not config.options.rebase_reference

    def initial_rollouts(self, config: LearnerConfig) -> int:
        return 1

    def default_centres(self, system) -> int:
        """20 centres: with 100, ``cartpole-band/k25`` succeeded in 0 of 2 seeds, as with 20."""
        return 20

    def check(self, config: LearnerConfig, system) -> None:
        """Every option of this learner runs on every system."""

    def first_policy(self, ctx: LearningContext) -> FirstPolicy:
        """CMA-ES on the simplified model, refined under the linearised propagation."""
        return cma_first_policy(ctx, ctx.config.options.cma, "linearise")

    def learn_model(self, ctx: LearningContext, first: FirstPolicy, records) -> LearnedModel:
        system, options = ctx.system, ctx.config.options
        if options.rebase_reference:
            return LearnedModel(_rebased_frame(ctx, first, records), system)
        states, controls = first.reference
        frame = ModelFrame.difference(
            states,
            controls,
            system.init_mean,
            system.init_cov,
            reference_inputs=options.reference_inputs,
        )
        return LearnedModel(frame, system)

    def improve(self, ctx, learned: LearnedModel, gp: FittedGP, start, index: int) -> Improvement:
        return Improvement(lbfgs_search(ctx, learned.model, gp.dynamics, start, index))


_reference = jax.jit(policy_reference, static_argnames=("policy", "horizon"))
"""The engine's :func:`~simpilco.engine.rebased.policy_reference`, compiled once per policy
shape and horizon."""


def _rebased_frame(ctx: LearningContext, first: FirstPolicy, records) -> RebasedFrame:
    """Each rollout of ``records`` paired with its own policy's simplified rollout."""
    system = ctx.system
    simplified = simplified_model(system.simplified_step)
    start = jnp.asarray(system.init_mean, dtype=float)
    references = tuple(
        _reference(
            simplified,
            ctx.policy,
            first.params if record.kind == "initial" else stored_policy_params(ctx.run, record),
            start,
            system.horizon,
        )
        for record in records
    )
    init = Gaussian(jnp.zeros_like(start), jnp.asarray(system.init_cov, dtype=float))
    return RebasedFrame(references, simplified, start, init, ctx.config.options.reference_inputs)
