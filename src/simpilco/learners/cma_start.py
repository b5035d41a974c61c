"""CMA-ES on a simplified model, refined: the search of a first policy and of each replan.

Thesis sec. 3.3.1: ``pi_initial`` minimises the saturating cost of
deterministic simplified-model rollouts, found by CMA-ES
(:func:`~simpilco.learners.anchored_search.anchored_cma` on a system with a
goal state, else :func:`~simpilco.learners.initial_policy.plain_cma`), then
refined by L-BFGS on its expected cost under the Gaussian propagation of the
same model (:func:`~simpilco.learners.refinement.refine_under_propagation`).
:mod:`~simpilco.learners.strategies.cma_first` makes it the first policy of
``difference`` and ``residual``; :mod:`~simpilco.learners.replan` searches
each corrected model with it.
"""

from __future__ import annotations

from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.context import CMA_PROGRESS, LearningContext
from simpilco.learners.initial_policy import InitialPolicy, plain_cma
from simpilco.learners.options import CMAOptions
from simpilco.learners.refinement import Refinement, refine_under_propagation

__all__ = ["anchored", "cma_search", "refine"]


def anchored(cma: CMAOptions, system) -> bool:
    """Whether the search is anchored at the goal: asked for, and the system has a goal state."""
    return cma.anchor and system.goal_state is not None


def cma_search(ctx: LearningContext, cma: CMAOptions, system, index: int) -> InitialPolicy:
    """CMA-ES (sec. 3.3.1) on ``system``'s simplified model, anchored when it has a goal."""
    options = dict(
        seed=ctx.seed(index, "cma"),
        sigma=cma.sigma,
        popsize=cma.popsize,
        generations=cma.generations,
        callback=ctx.progress(CMA_PROGRESS),
    )
    if anchored(cma, system):
        return anchored_cma(system, ctx.policy, **options)
    seed = ctx.seed(0, "policy-init")
    start = ctx.policy.init_params(seed, system.init_mean, system.init_cov)
    return plain_cma(system, ctx.policy, start, **options)


def refine(
    ctx: LearningContext, cma: CMAOptions, system, found: InitialPolicy, index: int, method: str
) -> Refinement:
    """:func:`refine_under_propagation` of a CMA-ES result on ``system``'s simplified model."""
    return refine_under_propagation(
        system,
        ctx.policy,
        found,
        iterations=cma.refine_iterations,
        method=method,
        seed=ctx.seed(index, "refine"),
        callback=ctx.progress(),
    )
