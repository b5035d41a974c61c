"""Gradient-based policy search on a learned model: L-BFGS on the expected long-term cost.

.. math::  J(\\theta) = \\sum_{t=1}^{H} \\mathbb{E}[c(x_t)], \\qquad
           \\theta^\\ast = \\arg\\min_\\theta J(\\theta),

``x_t`` the Gaussian state distribution that the learner's model predicts
under the policy ``pi_theta`` (moment matching, Deisenroth & Rasmussen
2011), ``dJ/dtheta`` exact by JAX. The parameters stay an
:class:`~simpilco.engine.RBFParams` pytree; :func:`~simpilco.learners.optimisers.lbfgs`
ravels them internally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simpilco.engine import Prediction, RBFParams, evaluate_policy
from simpilco.learners.context import LearningContext
from simpilco.learners.learner_model import LearnerModel
from simpilco.learners.optimisers import lbfgs

__all__ = ["SearchResult", "default_policy_iterations", "evaluate", "lbfgs_search"]


@dataclass(frozen=True)
class SearchResult:
    """A policy and what the learned model predicts for it.

    Attributes:
        J: predicted expected long-term cost.
        params: the policy's parameters.
        prediction: the predicted state distribution over the horizon.
        iterations: L-BFGS iterations made (0: evaluated only).
        restarts: L-BFGS restarts after a stalled line search.
        message: L-BFGS's stopping reason ("" when evaluated only).
    """

    J: float
    params: RBFParams
    prediction: Prediction
    iterations: int = 0
    restarts: int = 0
    message: str = ""


def default_policy_iterations(system) -> int:
    """L-BFGS iterations per policy optimisation: PILCO's 150 line searches
    for a cart-pole (``settings_cp.m``, ``opt.length``), 100 otherwise."""
    return 150 if system.state_dim == 4 else 100


def evaluate(ctx: LearningContext, model: LearnerModel, gp, params: RBFParams) -> SearchResult:
    """``J`` and the prediction of ``params`` on a learner's ``model`` with trained GP ``gp``."""
    dynamics = model.dynamics(gp, ctx.angles)
    J, _, prediction = evaluate_policy(
        ctx.policy, params, dynamics, ctx.cost, model.init, gradient=False
    )
    return SearchResult(float(J), params, prediction)


def lbfgs_search(
    ctx: LearningContext, model: LearnerModel, gp, start: RBFParams, index: int
) -> SearchResult:
    """L-BFGS on ``J`` from ``start``: the lowest ``J`` evaluated, its point and prediction.

    That is L-BFGS's own result, or a trial point of its line search that
    was lower still.
    """
    best: dict = {}
    dynamics = model.dynamics(gp, ctx.angles)

    def value_and_grad(params):
        J, grad, prediction = evaluate_policy(ctx.policy, params, dynamics, ctx.cost, model.init)
        J = float(J)
        if np.isfinite(J) and J < best.get("J", np.inf):
            best.update(J=J, params=params, prediction=prediction)
        return J, grad

    opt = lbfgs(
        value_and_grad,
        start,
        max_iterations=ctx.config.policy_iterations or default_policy_iterations(ctx.system),
        restarts=ctx.config.policy_restarts,
        seed=ctx.seed(index, "lbfgs"),
        callback=ctx.progress(),
    )
    if "params" not in best:
        raise RuntimeError("policy optimisation found no finite expected return")
    return SearchResult(
        best["J"], best["params"], best["prediction"], opt.iterations, opt.restarts, opt.message
    )
