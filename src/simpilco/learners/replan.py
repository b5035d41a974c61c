"""``residual``'s replanned policy search: a new CMA-ES search on each corrected model.

After the first rollout, L-BFGS from the previous policy stayed at
``J = 36`` of 40 on the band cart-pole, where a new CMA-ES search on the
corrected model swung it up (``docs/notes/residual-correction.md``). Each
iteration therefore also searches afresh, with ``replan_generations``
CMA-ES generations (300 by default, two thirds of the first search's: on
the corrected model of ``cartpole-band/k25``, seed 0, 300 generations found
a policy of cost 6.1 where 900 found 6.0, in a third of the time; a search
started from the previous policy instead stayed at 31-37 with 150-300
generations). A stiffer band needs more: with ``replan_extension`` (300 by
default) the search's chosen run goes on, up to that many generations more, while
its policy fails on the corrected model from the mean start or from more than half
of its held-out starts (:func:`~simpilco.learners.anchored_search.anchored_cma`). On
the first corrected models of ``cartpole-band/k120`` (two runs, three CMA-ES seeds
each, ``perf/replan_budget.py``) 300 generations gave policies that pass the success
test from a median 17 % and 9 % of 100 fresh starts, 900 from 50 % and 59 %, and 300
with an extension of 300 or 600 from 41 % and 59 %; on ``k50``'s, 300 generations from
3 % and 8 %, with either extension from 8 % and 33-34 %. In whole runs (``k50`` seeds
0-3, ``k120`` seeds 0-1) both extensions needed 19 real rollouts in all, and 300 cost
less time. The search then picks one of the results:

* ``replan_select = "predicted"``: the CMA-ES policy refined under the
  corrected model's propagation, then L-BFGS with the GP; the lower
  predicted ``J`` of it and of ``warm`` (below);
* ``replan_select = "sampled"``: the CMA-ES policy refined by continuation
  (:func:`~simpilco.learners.refinement.refine_by_continuation`), then
  L-BFGS with the GP; with ``replan_continue = "every"`` the policies of the
  search's other CMA-ES runs are refined by continuation as well. Among the
  CMA-ES policies, every stage of their continuations and the two L-BFGS
  results (named ``cma``, ``continuation_<s>``; for the other runs, numbered
  2, 3, ... in the order they ran, ``cma_run<k>``, ``continuation_<s>_run<k>``;
  then ``replan`` and ``warm``: L-BFGS from the previous policy, in the first learned
  iteration the first policy itself unless ``warm_from_first``),
  the one with the lowest mean cost
  over sampled rollouts of the corrected model plus the GP's mean
  (:func:`~simpilco.learners.residual.with_gp_mean`). The Gaussian
  propagation cannot tell these candidates apart on ``cartpole-band/k50``:
  it puts a CMA-ES swing-up at ``J = 38`` of 40 where its sampled rollouts
  cost 17.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, NamedTuple

import numpy as np
from jax.flatten_util import ravel_pytree

from simpilco.learners.cma_start import cma_search, refine
from simpilco.learners.context import LearningContext
from simpilco.learners.initial_policy import InitialPolicy, sampled_costs
from simpilco.learners.policy_search import SearchResult, evaluate, lbfgs_search
from simpilco.learners.refinement import CONTINUATION_SCALES, refine_by_continuation
from simpilco.learners.residual import with_gp_mean

__all__ = [
    "SAMPLED_PARTS",
    "SAMPLED_STARTS",
    "WARM_PART",
    "Replanned",
    "choose_among_continued",
    "continuation",
    "continuation_iterations",
    "replan",
    "replan_generations",
]

SAMPLED_STARTS = 100
"""Initial states of the sampled rollouts that ``replan_select = "sampled"`` scores with."""

SAMPLED_PARTS = {
    "L-BFGS from the previous policy": "seconds_lbfgs_warm",
    "CMA-ES on the corrected model": "cma_seconds",
    "refining the CMA-ES policy by continuation": "seconds_continuation",
    "L-BFGS from the continued policy": "seconds_lbfgs_replan",
    "choosing on sampled rollouts": "seconds_sampled",
}
"""The parts of ``residual``'s search with ``replan_select = "sampled"``, in order: the name
the progress line shows for each, and the key of its seconds in the search's record."""
WARM_PART, _CMA, _CONTINUATION, _LBFGS, _CHOICE = SAMPLED_PARTS


class Replanned(NamedTuple):
    """What :func:`replan` ran and chose."""

    result: SearchResult
    """The chosen policy's search result."""
    record: dict[str, Any]
    """The comparison's metrics (``metrics.jsonl``'s ``replan``)."""
    candidates: np.ndarray | None = None
    """With ``replan_select = "sampled"``, the candidates' flat parameters ``(P, n)`` in the
    order of the record's ``sampled_costs``."""


def continuation_iterations(options) -> int:
    """L-BFGS iterations per stage of the continuation: half the refinement's."""
    return max(options.cma.refine_iterations // 2, 1)


def replan_generations(options) -> int:
    """Most CMA-ES generations of a replanned search: ``replan_generations``, or the first
    search's ``cma.generations`` when it is 0."""
    return options.replan_generations or options.cma.generations


def continuation(ctx: LearningContext, system, theta, index: int, callback=None) -> list:
    """The replan's continuation of the flat policy ``theta`` on ``system`` (its stages, in the
    order of ``CONTINUATION_SCALES``), with the iteration's budget, propagation and seed."""
    options = ctx.config.options
    return refine_by_continuation(
        system,
        ctx.policy,
        theta,
        iterations=continuation_iterations(options),
        method=options.residual_moments,
        seed=ctx.seed(index, "refine"),
        callback=callback,
    )


def replan(ctx: LearningContext, learned, dynamics, warm: SearchResult, index: int) -> Replanned:
    """CMA-ES on the corrected model, refined, then L-BFGS; the better of it and ``warm``.

    With ``replan_select = "sampled"`` the record includes the seconds of each
    part of the search (``cma_seconds``, ``seconds_continuation``,
    ``seconds_lbfgs_replan``, ``seconds_sampled``) and the candidates are kept.
    """
    options = ctx.config.options
    ctx.reporter.update(_CMA)
    cma = dataclasses.replace(options.cma, generations=replan_generations(options))
    found = cma_search(ctx, cma, learned.system, index, options.replan_extension)
    record = {
        "cma_cost": found.cost,
        "cma_generations": found.generations,
        "cma_seconds": found.seconds,
    }
    if options.replan_select == "sampled":
        return choose_among_continued(ctx, learned, dynamics, warm, found, record, index)
    if options.cma.refine_iterations > 0:
        refined = refine(ctx, options.cma, learned.system, found, index, options.residual_moments)
        found = refined.policy
        # J of the corrected model without the GP, before and after: where a
        # swing-up of the deterministic search is lost (k = 50: cost 4.6
        # deterministic, J = 35.6 after L-BFGS with the GP).
        record |= {"refine_J_before": refined.J_before, "refine_J_after": refined.J_after}
    ctx.reporter.update("L-BFGS from the CMA-ES policy")
    searched = lbfgs_search(
        ctx, learned.model, dynamics, ctx.params_from_vector(found.theta), index
    )
    chosen = "replan" if searched.J < warm.J else "warm"
    record |= {"J_warm": warm.J, "J_replan": searched.J, "chosen": chosen}
    return Replanned(searched if chosen == "replan" else warm, record)


def choose_among_continued(
    ctx: LearningContext,
    learned,
    dynamics,
    warm: SearchResult,
    found: InitialPolicy,
    record: dict,
    index: int,
) -> Replanned:
    """The sampled replan (module docstring) from the CMA-ES result ``found``.

    Each continued CMA-ES run (``found.theta``, with ``replan_continue =
    "every"`` also ``found.others``) and its continuation stages, L-BFGS with
    the GP from the first run's last stage, and ``warm`` are scored on the same
    sampled starts; the lowest mean cost is chosen. ``record`` is extended with
    each part's seconds and every candidate's sampled cost.
    """
    options = ctx.config.options
    clock = time.perf_counter()
    ctx.reporter.update(_CONTINUATION)
    continued = [found.theta]
    if options.replan_continue == "every":
        continued += found.others
    runs = [continuation(ctx, learned.system, theta, index, ctx.progress()) for theta in continued]
    record["seconds_continuation"] = time.perf_counter() - clock
    clock = time.perf_counter()
    ctx.reporter.update(_LBFGS)
    searched = lbfgs_search(
        ctx, learned.model, dynamics, ctx.params_from_vector(runs[0][-1]), index
    )
    record["seconds_lbfgs_replan"] = time.perf_counter() - clock
    clock = time.perf_counter()
    ctx.reporter.update(_CHOICE)
    names, flats = [], []
    for run, (theta, stages) in enumerate(zip(continued, runs, strict=True)):
        suffix = "" if run == 0 else f"_run{run + 1}"
        names += [f"cma{suffix}", *(f"continuation_{s:g}{suffix}" for s in CONTINUATION_SCALES)]
        flats += [theta, *stages]
    names += ["replan", "warm"]
    flats = np.stack(
        [
            *flats,
            np.asarray(ravel_pytree(searched.params)[0]),
            np.asarray(ravel_pytree(warm.params)[0]),
        ]
    )
    rng = np.random.default_rng(ctx.seed(index, "sampled"))
    starts = ctx.system.sample_initial_states(rng, SAMPLED_STARTS)
    model = with_gp_mean(learned.system.simplified_step, dynamics, ctx.angles)
    costs = sampled_costs(model, ctx.system, ctx.policy, flats, starts)
    record["seconds_sampled"] = time.perf_counter() - clock
    best = int(np.argmin(costs))
    chosen = names[best]
    if chosen == "replan":
        result = searched
    elif chosen == "warm":
        result = warm
    else:
        result = evaluate(ctx, learned.model, dynamics, ctx.params_from_vector(flats[best]))
    record |= {
        "J_warm": warm.J,
        "J_replan": searched.J,
        "J_chosen": result.J,
        "chosen": chosen,
        "sampled_costs": dict(zip(names, (float(c) for c in costs), strict=True)),
    }
    return Replanned(result, record, flats)
