"""Refining the CMA-ES policy under the Gaussian propagation the learners predict with.

Not in the thesis. CMA-ES (:mod:`simpilco.learners.initial_policy`)
scores deterministic rollouts, so it can return a policy whose rollouts
succeed from every start it tried while the Gaussian propagation the
learners predict with calls it a failure: on ``cartpole-band/k25`` the
CMA-ES policy's simplified-model cost is 8.4 (median of 30 noisy rollouts
from random starts, all 30 successes), but its expected cost under the
linearised propagation of ``N(mu_0, S_0)`` through the same model is 36
of 40. L-BFGS started there sees a flat, pessimistic ``J`` and stays. So
the CMA-ES result is refined by L-BFGS on

.. math::  J_f(\\theta) = \\sum_{t=1}^H \\mathbb{E}[c(x_t)], \\qquad
           x_{t+1} = f(x_t, \\pi_\\theta(x_t)),\\ x_0 \\sim \\mathcal N(\\mu_0, \\Sigma_0),

the residual model's propagation (:mod:`simpilco.engine.residual`) with
``g = 0``. On that cart-pole 200 iterations (10 s) take ``J_f`` from 36 to
7.5, and the refined policy's 30 rollouts cost 7.6 (28 successes): the
prediction now matches the rollouts. The refined policy is kept only if
``J_f`` fell.

:func:`refine_by_continuation` widens the initial distribution stage by
stage (the ``residual`` learner's replan).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from simpilco.engine import Gaussian, RBFPolicy, SaturatingCost, evaluate_policy
from simpilco.engine.residual import ResidualDynamics
from simpilco.learners.initial_policy import InitialPolicy, finish_search, unravel_flat
from simpilco.learners.optimisers import lbfgs
from simpilco.learners.residual import ResidualFrame

__all__ = [
    "CONTINUATION_SCALES",
    "Refinement",
    "SimplifiedPropagation",
    "refine_by_continuation",
    "refine_under_propagation",
    "simplified_propagation",
]


@dataclass(frozen=True)
class Refinement:
    """Result of :func:`refine_under_propagation`.

    Attributes:
        policy: the refined :class:`InitialPolicy` (the input one if ``J_f`` did not fall;
            its ``seconds`` include the refinement).
        J_before, J_after: ``J_f`` of the CMA-ES policy and of the one kept.
        iterations: L-BFGS iterations made.
        seconds: wall time of the refinement.
    """

    policy: InitialPolicy
    J_before: float
    J_after: float
    iterations: int
    seconds: float


class SimplifiedPropagation(NamedTuple):
    """The residual model of a system with ``g = 0``, its cost and initial distribution: what
    :func:`~simpilco.engine.evaluate_policy` takes after the policy and its parameters."""

    dynamics: ResidualDynamics
    cost: SaturatingCost
    init: Gaussian


def simplified_propagation(
    system, method: str = "linearise", scale: float = 1.0
) -> SimplifiedPropagation:
    """``J_f``'s model (module docstring) of ``system``'s simplified model, propagated by
    ``method`` from ``N(mu_0, scale S_0)``."""
    frame = ResidualFrame.for_system(system, method)
    init = frame.init if scale == 1.0 else Gaussian(frame.init.mean, scale * frame.init.cov)
    return SimplifiedPropagation(
        frame.dynamics(None, system.angle_indices), SaturatingCost.from_spec(system.cost), init
    )


def _propagation_objective(system, policy: RBFPolicy, method: str, scale: float = 1.0):
    """``flat -> (J_f, dJ_f/dflat)`` of the module docstring, from ``N(mu_0, scale S_0)``."""
    unravel = unravel_flat(policy)
    propagation = simplified_propagation(system, method, scale)

    def value_and_grad(flat):  # the residual model's J with no GP: g = 0
        params = unravel(jnp.asarray(flat))
        J, grad, _ = evaluate_policy(policy, params, *propagation)
        return float(J), np.asarray(ravel_pytree(grad)[0])

    return value_and_grad


def refine_under_propagation(
    system,
    policy: RBFPolicy,
    found: InitialPolicy,
    *,
    iterations: int,
    method: str = "linearise",
    seed: int = 0,
    callback: Callable[[int, float], None] | None = None,
) -> Refinement:
    """L-BFGS on ``J_f`` (module docstring) from the CMA-ES policy ``found``."""
    started = time.perf_counter()
    value_and_grad = _propagation_objective(system, policy, method)
    before = value_and_grad(found.theta)[0]
    opt = lbfgs(
        value_and_grad,
        np.asarray(found.theta),
        max_iterations=iterations,
        restarts=1,
        seed=seed,
        callback=callback,
    )
    seconds = time.perf_counter() - started
    if not opt.value < before:
        kept = replace(found, seconds=found.seconds + seconds)
        return Refinement(kept, before, before, opt.iterations, seconds)
    refined = finish_search(  # its seconds: the search's and the refinement's
        system,
        policy,
        opt.x,
        started - found.seconds,
        found.generations,
        found.evaluations,
        found.runs,
    )
    return Refinement(refined, before, float(opt.value), opt.iterations, seconds)


CONTINUATION_SCALES = (1e-4, 0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)
"""Factors of ``S_0`` of :func:`refine_by_continuation`'s stages."""


def refine_by_continuation(
    system,
    policy: RBFPolicy,
    theta: np.ndarray,
    *,
    iterations: int,
    method: str = "linearise",
    seed: int = 0,
    scales: tuple[float, ...] = CONTINUATION_SCALES,
    callback: Callable[[int, float], None] | None = None,
) -> list[np.ndarray]:
    """The policies of L-BFGS on ``J_f`` from ``N(mu_0, s S_0)``, ``s`` growing stage by stage.

    Each stage starts from the previous stage's policy (the first from
    ``theta``) and keeps it where ``J_f`` did not fall. The point: with a
    tiny ``s`` the Gaussian propagation is nearly the deterministic rollout
    CMA-ES scored, so L-BFGS starts where a swing-up is visible, and each
    widening asks for a little more robustness. On ``cartpole-band/k50``
    the plain refinement at ``s = 1`` moved a CMA-ES swing-up (mean-start
    cost 4.5) to a policy that does not swing up (cost 35), because the
    linearised ``J_f`` of the swing-up is 38 of 40 while 1000 sampled
    rollouts from ``N(mu_0, S_0)`` cost 17.4 on average
    (``docs/notes/residual-correction.md``, "Where the k = 50 swing-up is lost").
    Returns one policy per stage, in the order of ``scales``.
    """
    stages = []
    current = np.asarray(theta, dtype=float)
    for stage, scale in enumerate(scales):
        value_and_grad = _propagation_objective(system, policy, method, scale)
        before = value_and_grad(current)[0]
        opt = lbfgs(
            value_and_grad,
            current,
            max_iterations=iterations,
            restarts=1,
            seed=seed + stage,
            callback=callback,
        )
        if opt.value < before:
            current = np.asarray(opt.x)
        stages.append(current)
    return stages
