"""The ``difference`` learner's first policy: CMA-ES on the simplified model alone.

Thesis sec. 3.3.1: the initial policy ``pi_initial`` minimises the
saturating cost of deterministic simplified-model rollouts; CMA-ES (pycma)
searches the RBF policy's parameters, a whole population per jitted,
vmapped call.

Two parameterisations of the search:

* **plain** (the thesis', :func:`plain_cma`): CMA-ES on every centre, target
  and lengthscale of the RBF policy, from PILCO's initialisation, on the
  rollout from the initial-state mean. Enough for the pendulums.
* **anchored** (:mod:`~simpilco.learners.anchored_search`, used when the
  system declares ``goal_state``): half the centres balance at the goal by
  construction and CMA-ES searches the swing-up half.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost, cost
from simpilco.engine.rebased import deterministic_rollout
from simpilco.engine.residual import simplified_model
from simpilco.learners.optimisers import cmaes
from simpilco.systems.rollout import Rollout

__all__ = [
    "InitialPolicy",
    "finish_search",
    "plain_cma",
    "rollouts_from",
    "rollouts_succeed",
    "sampled_costs",
    "simplified_rollout",
    "unravel_flat",
]


@dataclass(frozen=True)
class InitialPolicy:
    """Result of the CMA-ES search.

    Attributes:
        theta: flat policy parameters (``ravel_pytree`` layout of ``RBFParams``).
        states, controls: its deterministic simplified-model rollout from
            the initial-state mean, ``(H+1, D)`` and ``(H, F)`` (the reference).
        cost: the rollout's summed saturating cost.
        generations, evaluations: CMA-ES effort, over all runs.
        runs: independent CMA-ES runs made.
        seconds: wall time.
        others: flat parameters of the runs not chosen, in the order they ran (the anchored
            search; empty for one run).
    """

    theta: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    cost: float
    generations: int
    evaluations: int
    runs: int
    seconds: float
    others: tuple[np.ndarray, ...] = ()


def simplified_rollout(system, policy: RBFPolicy, params: RBFParams, x0):
    """Deterministic simplified-model rollout: states ``(H+1, D)``, controls ``(H, F)``."""
    return deterministic_rollout(system.simplified_step, policy, params, x0, system.horizon)


@cache
def unravel_flat(policy: RBFPolicy):
    """Flat vector -> ``RBFParams`` of ``policy`` (the ``ravel_pytree`` layout of ``theta``)."""
    D = policy.state_dim
    with jax.ensure_compile_time_eval():  # concrete, even when first asked inside a trace
        return ravel_pytree(policy.init_params(0, np.zeros(D), np.eye(D)))[1]


# The searches' compiled programs take the simplified model as a traced pytree
# (``simplified_model``), so a ``residual`` run's CMA-ES on each newly corrected
# model reuses them.
@partial(jax.jit, static_argnames=("policy", "horizon", "angles"))
def _mean_costs(model, policy, flats, starts, saturating, horizon, angles):
    """``(P,)`` summed saturating cost of each flat policy ``(P, n)``, averaged over ``starts``."""

    def one(flat):
        params = unravel_flat(policy)(flat)
        states = jax.vmap(lambda x0: deterministic_rollout(model, policy, params, x0, horizon)[0])(
            starts
        )
        return cost(saturating, states[:, 1:], angles).sum(-1).mean()

    return jax.vmap(one)(flats)


@partial(jax.jit, static_argnames=("policy", "horizon"))
def rollouts_from(model, policy, flat, starts, horizon):
    """States ``(S, H+1, D)`` and controls ``(S, H, F)`` of one flat policy from each start."""
    params = unravel_flat(policy)(flat)
    return jax.vmap(lambda x0: deterministic_rollout(model, policy, params, x0, horizon))(starts)


def rollouts_succeed(model, system, policy: RBFPolicy, flat, starts) -> list[bool]:
    """Whether the deterministic rollout of ``model`` under the flat policy ``flat`` from each
    of ``starts`` ``(S, D)`` passes ``system.is_success``."""
    flat, starts = jnp.asarray(flat), jnp.asarray(starts)
    xs, us = (np.asarray(a) for a in rollouts_from(model, policy, flat, starts, system.horizon))
    times = system.dt * np.arange(system.horizon + 1)
    return [system.is_success(Rollout(x, u, times)) for x, u in zip(xs, us, strict=True)]


def finish_search(system, policy, flat, started, generations, evaluations, runs):
    """:class:`InitialPolicy` of the flat parameters ``flat``, with its simplified-model rollout
    from the initial-state mean; ``started`` is the search's ``time.perf_counter()`` start."""
    x0 = jnp.asarray(system.init_mean, dtype=float)
    model = simplified_model(system.simplified_step)
    states, controls = (
        a[0] for a in rollouts_from(model, policy, jnp.asarray(flat), x0[None], system.horizon)
    )
    angles = tuple(system.angle_indices)
    total = float(cost(SaturatingCost.from_spec(system.cost), states[1:], angles).sum())
    return InitialPolicy(
        np.asarray(flat),
        np.asarray(states),
        np.asarray(controls),
        total,
        generations,
        evaluations,
        runs,
        time.perf_counter() - started,
    )


def plain_cma(
    system,
    policy: RBFPolicy,
    start: RBFParams,
    *,
    seed: int,
    sigma: float,
    popsize: int,
    generations: int,
    callback: Callable[[int, float], None] | None = None,
) -> InitialPolicy:
    """CMA-ES on all RBF parameters, from ``start``, on the mean-start rollout's cost."""
    started = time.perf_counter()
    flat0, _ = ravel_pytree(start)
    x0 = jnp.asarray(system.init_mean, dtype=float)
    sat, angles = SaturatingCost.from_spec(system.cost), tuple(system.angle_indices)
    model = simplified_model(system.simplified_step)

    def batch(X):
        return _mean_costs(model, policy, X, x0[None], sat, system.horizon, angles)

    result = cmaes(
        lambda X: np.asarray(batch(jnp.asarray(X))),
        np.asarray(flat0),
        sigma=sigma,
        popsize=popsize,
        max_generations=generations,
        seed=seed,
        callback=callback,
    )
    return finish_search(
        system, policy, result.x, started, result.iterations, result.evaluations, 1
    )


def sampled_costs(model, system, policy: RBFPolicy, flats, starts, cost=None) -> np.ndarray:
    """``(P,)`` summed saturating cost of each flat policy, averaged over deterministic rollouts
    of the one-step ``model`` (a :func:`~simpilco.engine.residual.simplified_model`) from
    each of ``starts`` ``(S, D)``: a Monte Carlo estimate of ``J`` when the starts are
    drawn from ``N(mu_0, S_0)``. ``cost`` (a :class:`~simpilco.systems.spec.CostSpec`)
    replaces the system's."""
    sat = SaturatingCost.from_spec(system.cost if cost is None else cost)
    angles = tuple(system.angle_indices)
    flats = jnp.asarray(np.atleast_2d(flats))
    values = _mean_costs(model, policy, flats, jnp.asarray(starts), sat, system.horizon, angles)
    return np.asarray(values)
