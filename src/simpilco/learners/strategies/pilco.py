"""``pilco``: standard PILCO (Deisenroth & Rasmussen 2011).

``initial_rollouts`` rollouts with random controls, then repeat: train the
GP on every ``(x_t, u_t) -> x_{t+1} - x_t``, optimise the RBF policy by
L-BFGS on ``J(theta)`` from the previous one, run it on the real system.
"""

from __future__ import annotations

from simpilco.learners.config import LearnerConfig
from simpilco.learners.context import LearningContext
from simpilco.learners.frame import ModelFrame
from simpilco.learners.model_fit import FittedGP
from simpilco.learners.policy_search import lbfgs_search
from simpilco.learners.strategies.protocol import FirstPolicy, Improvement, LearnedModel

__all__ = ["Pilco"]


class Pilco:
    """Standard PILCO: random first rollouts, a GP on the real state, L-BFGS."""

    name = "pilco"
    first_stage = "random controls"

    def models_the_reference(self, config: LearnerConfig) -> bool:
        return False

    def initial_rollouts(self, config: LearnerConfig) -> int:
        return config.options.initial_rollouts

    def default_centres(self, system) -> int:
        """PILCO's 100 centres on a cart-pole (``settings_cp.m``), 20 otherwise.

        Measured on ``cartpole``: 5 of 5 seeds succeeded with 100 centres,
        2 of 5 with 10.
        """
        return 100 if system.state_dim == 4 else 20

    def check(self, config: LearnerConfig, system) -> None:
        """Every option of this learner runs on every system."""

    def first_policy(self, ctx: LearningContext) -> FirstPolicy:
        """PILCO's initialisation: centres drawn from the initial distribution."""
        system = ctx.system
        seed = ctx.seed(0, "policy-init")
        return FirstPolicy(ctx.policy.init_params(seed, system.init_mean, system.init_cov))

    def learn_model(self, ctx: LearningContext, first: FirstPolicy, records) -> LearnedModel:
        system = ctx.system
        frame = ModelFrame.real_state(
            system.horizon, system.init_mean, system.init_cov, system.control_dim
        )
        return LearnedModel(frame, system)

    def improve(self, ctx, learned: LearnedModel, gp: FittedGP, start, index: int) -> Improvement:
        return Improvement(lbfgs_search(ctx, learned.model, gp.dynamics, start, index))
