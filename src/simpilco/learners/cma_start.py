"""The first policy of ``difference`` and ``residual``: CMA-ES on the simplified model, refined.

Thesis sec. 3.3.1: ``pi_initial`` minimises the saturating cost of
deterministic simplified-model rollouts, found by CMA-ES
(:func:`~simpilco.learners.anchored_search.anchored_cma` on a system with a
goal state, else :func:`~simpilco.learners.initial_policy.plain_cma`), then
refined by L-BFGS on its expected cost under the Gaussian propagation of the
same model (:func:`~simpilco.learners.refinement.refine_under_propagation`).
The result is stored in the run's ``reference.npz`` before it runs, and read
back from there when the run is resumed.
"""

from __future__ import annotations

import numpy as np

from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.context import CMA_PROGRESS, LearningContext
from simpilco.learners.initial_policy import InitialPolicy, plain_cma
from simpilco.learners.options import CMAOptions
from simpilco.learners.refinement import Refinement, refine_under_propagation
from simpilco.learners.strategies.protocol import FirstPolicy

__all__ = ["REFERENCE_FILE", "cma_first_policy", "cma_search", "refine"]

REFERENCE_FILE = "reference.npz"
"""The run file of the first policy and its simplified-model reference."""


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


def _search(ctx: LearningContext, cma: CMAOptions, method: str) -> dict[str, np.ndarray]:
    """The arrays of ``reference.npz``: :func:`cma_search`, then :func:`refine`."""
    system, reporter = ctx.system, ctx.reporter
    reporter.begin(
        f"CMA-ES on the simplified model ({'anchored' if anchored(cma, system) else 'plain'})"
    )
    found = cma_search(ctx, cma, system, 0)
    reporter.end()
    reporter.log(
        f"CMA-ES: simplified-model cost {found.cost:.2f} after {found.generations} "
        f"generations in {found.runs} run(s) ({found.seconds:.1f} s)"
    )
    refinement = {}
    if cma.refine_iterations > 0:
        reporter.begin("refining the CMA-ES policy under the propagation")
        refined = refine(ctx, cma, system, found, 0, method)
        reporter.end()
        reporter.log(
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


def cma_first_policy(ctx: LearningContext, cma: CMAOptions, method: str) -> FirstPolicy:
    """The first policy: read from ``reference.npz``, or searched and written there first."""
    stored = ctx.run.load_arrays(REFERENCE_FILE)
    if stored is None:
        stored = _search(ctx, cma, method)
        ctx.run.save_arrays(REFERENCE_FILE, stored)
    metrics = {
        "cma_generations": int(stored["cma_generations"]),
        "cma_cost": float(stored["cma_cost"]),
    }
    for key in ("refine_J_before", "refine_J_after", "refine_iterations"):
        if key in stored:  # absent in runs made without the refinement
            metrics[key] = stored[key].item()
    metrics["seconds_policy"] = float(stored["cma_seconds"])
    return FirstPolicy(
        ctx.params_from_vector(stored["theta"]),
        runs_first=True,
        file=REFERENCE_FILE,
        metrics=metrics,
        reference=(stored["states"], stored["controls"]),
    )
