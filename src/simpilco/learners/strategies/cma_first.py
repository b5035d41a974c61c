"""The first policy of ``difference`` and ``residual``: CMA-ES on the simplified model, refined.

The search is :mod:`~simpilco.learners.cma_start`'s. Its result is stored in
the run's ``reference.npz`` before it runs, and read back from there when the
run is resumed.
"""

from __future__ import annotations

import numpy as np

from simpilco.learners.cma_start import anchored, cma_search, refine
from simpilco.learners.context import LearningContext
from simpilco.learners.options import CMAOptions
from simpilco.learners.strategies.protocol import FirstPolicy

__all__ = ["REFERENCE_FILE", "cma_first_policy"]

REFERENCE_FILE = "reference.npz"
"""The run file of the first policy and its simplified-model reference."""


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
