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

import dataclasses
import math

from simpilco.learners.anchored_search import anchored_cma, spread_centres
from simpilco.learners.context import CMA_PROGRESS, LearningContext
from simpilco.learners.initial_policy import InitialPolicy, plain_cma
from simpilco.learners.options import CMAOptions
from simpilco.learners.refinement import Refinement, refine_under_propagation

__all__ = ["anchored", "automatic_popsize", "cma_search", "refine", "with_popsize"]


def anchored(cma: CMAOptions, system) -> bool:
    """Whether the search is anchored at the goal: asked for, and the system has a goal state."""
    return cma.anchor and system.goal_state is not None


def automatic_popsize(cma: CMAOptions, system, n_centres: int) -> int:
    """The population of ``cma_popsize = 0`` for an RBF policy of ``n_centres`` on ``system``.

    pycma's default ``4 + floor(3 ln n)`` for the anchored search on a system of one degree of
    freedom (a state of at most 2 coordinates), whose ``n`` searched parameters are the spread
    centres' targets; 40 otherwise. Measured on the first search
    (``docs/notes/policy-search-gradients.md``, section 5): on the spring pendulums
    (``n = 10``) 10 candidates found policies whose real rollouts succeeded as often as those of
    40, in a third of the time; on ``cartpole-band/k25`` fewer than 40 found worse policies,
    with ``n = 50`` (15 or 20 candidates) and with ``n = 10`` (10 candidates).
    """
    if not (anchored(cma, system) and system.state_dim <= 2):
        return 40
    searched = spread_centres(n_centres) * system.control_dim
    return 4 + int(3 * math.log(searched))


def with_popsize(cma: CMAOptions, system, n_centres: int) -> CMAOptions:
    """``cma`` with ``popsize = 0`` made :func:`automatic_popsize`."""
    if cma.popsize:
        return cma
    return dataclasses.replace(cma, popsize=automatic_popsize(cma, system, n_centres))


def cma_search(
    ctx: LearningContext, cma: CMAOptions, system, index: int, extension: int = 0
) -> InitialPolicy:
    """CMA-ES (sec. 3.3.1) on ``system``'s simplified model, anchored when it has a goal;
    the anchored search with ``extension`` generations for a chosen run that falls short
    (:func:`~simpilco.learners.anchored_search.anchored_cma`)."""
    cma = with_popsize(cma, system, ctx.policy.n_centres)
    options = dict(
        seed=ctx.seed(index, "cma"),
        sigma=cma.sigma,
        popsize=cma.popsize,
        generations=cma.generations,
        callback=ctx.progress(CMA_PROGRESS),
    )
    if anchored(cma, system):
        return anchored_cma(system, ctx.policy, extension=extension, **options)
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
