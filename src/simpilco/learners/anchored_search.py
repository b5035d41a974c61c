"""CMA-ES on the swing-up half of an RBF policy whose other half is anchored to the goal's LQR.

Used for the first policy when the system declares ``goal_state`` (the
equilibrium its cost's target belongs to), and by ``residual``'s replanning
on each corrected model. Half the centres sit near the goal and their
targets are *not* searched: for every candidate they are fitted to the
discrete-time LQR of the model linearised at the goal, so every candidate
balances once it is near the top. CMA-ES searches only the other centres'
targets (the swing-up), on the cost averaged over a fixed set of initial
states. On the cart-pole, plain CMA-ES found no policy that balances in 5 of
5 seeds; the anchored search found one in 5 of 5
(``docs/notes/cma-initial-policy-study.md``).

The parameterisation, for targets ``t = [t_g; t_s]`` of the goal and spread
centres: the RBF policy's pre-squash control at features ``f`` is
``g(f) = k(f, C) (K + sn^2 I)^{-1} t = Phi(f) t`` (linear in ``t``). With
``z*_j`` the inverse-squashed LQR control ``-K (x_j - x_goal)`` at states
``x_j`` near the goal, weighted least squares gives

.. math::  t_g = (P_g^T W P_g + \\epsilon I)^{-1} P_g^T W (z^* - P_s t_s)
               = a - B t_s,

so a candidate ``t_s`` determines the whole policy.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
from jax.flatten_util import ravel_pytree

from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost, cost
from simpilco.engine.policies import RBF_NOISE_STD, RBF_SIGNAL_STD, squash
from simpilco.engine.residual import simplified_model
from simpilco.engine.trig import features
from simpilco.learners.initial_policy import (
    InitialPolicy,
    finish_search,
    rollouts_succeed,
    sampled_costs,
)
from simpilco.learners.optimisers import CMARun, OptimisationResult
from simpilco.learners.residual import batched_step
from simpilco.systems.integrate import open_loop_trajectory

__all__ = ["SearchDraws", "anchored_cma", "search_draws", "spread_centres"]

_LQR_R = 0.1
"""Control weight of the goal LQR (the state weight is the cost's Hessian)."""
_GOAL_SAMPLE_STD = 0.3
"""Spread of the perturbed goal states the LQR is fitted on."""
_GOAL_CENTRE_STD = 0.5
"""Spread of the goal centres around the goal."""
_GOAL_WEIGHT = 30.0
"""Weight of the goal itself in the fit (no bias at the equilibrium)."""
_ANGLE_LENGTHSCALE = 0.7
"""Lengthscale of the sin/cos features (PILCO's cart-pole policy uses 0.7)."""
_REJECT_KERNEL = 0.1
"""A spread centre must have kernel value below this with the goal."""
EXTENSION_TARGET = 0.5
"""Share of the held-out starts the chosen run's policy must succeed from (and from the mean)
for an extended search (``extension > 0``) to stop before its extension is spent."""


@jax.jit
def _jacobians(model, x, u):
    """``(df/dx, df/du)`` of the model at ``(x, u)``."""
    return jax.jacobian(model, argnums=(0, 1))(x, u)


@partial(jax.jit, static_argnums=2)
def _cost_hessian(saturating: SaturatingCost, x, angles: tuple[int, ...]):
    """The Hessian of the saturating cost at the state ``x`` (D,)."""
    return jax.hessian(lambda x: cost(saturating, x[None], angles)[0])(x)


@jax.jit
def _trajectories(model, x0s, controls):
    """States ``(N, H+1, D)`` of the model from ``x0s`` (N, D) under ``controls`` (N, H, F)."""
    return jax.vmap(partial(open_loop_trajectory, model))(x0s, controls)


class _GoalFit:
    """LQR at the goal and the states and pre-squash controls the goal centres fit."""

    def __init__(self, system, rng: np.random.Generator):
        D, F = system.state_dim, system.control_dim
        self.goal = np.asarray(system.goal_state, dtype=float)
        self.angles = list(system.angle_indices)
        u_max = float(system.u_max)
        goal, model = jnp.asarray(self.goal), simplified_model(system.simplified_step)
        A, B = (np.asarray(j) for j in _jacobians(model, goal, jnp.zeros(F)))
        sat = SaturatingCost.from_spec(system.cost)
        Q = np.asarray(_cost_hessian(sat, goal, tuple(self.angles)))
        Q = 0.5 * (Q + Q.T) + 1e-6 * np.eye(D)
        R = _LQR_R * np.eye(F)
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
        self.gain = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)

        # States the saturated LQR visits from perturbed goal states (20 x 20 steps).
        x = self.goal + _GOAL_SAMPLE_STD * rng.standard_normal((20, D))
        visited = [self.goal[None], x]
        for _ in range(19):
            x = np.asarray(batched_step(model, jnp.asarray(x), jnp.asarray(self.lqr(x, u_max))))
            visited.append(x)
        X = np.concatenate(visited)
        X = X[np.all(np.abs(self.offset(X)) < 5 * _GOAL_SAMPLE_STD + 2.0, axis=1)]
        U = self.lqr(X, 0.95 * u_max)
        grid = np.linspace(-np.pi / 2, np.pi / 2, 20001)  # squash is monotone here
        self.pre_squash = np.interp(U, np.asarray(squash(jnp.asarray(grid), u_max)), grid)
        self.features = np.asarray(features(jnp.asarray(X), tuple(self.angles)))
        self.weights = np.ones(len(X))
        self.weights[0] = _GOAL_WEIGHT

    def offset(self, x: np.ndarray) -> np.ndarray:
        """``x - goal`` with angle differences wrapped to ``[-pi, pi)``."""
        d = np.array(x - self.goal)
        d[..., self.angles] = (d[..., self.angles] + np.pi) % (2 * np.pi) - np.pi
        return d

    def lqr(self, x: np.ndarray, limit: float) -> np.ndarray:
        return np.clip(-self.offset(x) @ self.gain.T, -limit, limit)


def spread_centres(n_centres: int) -> int:
    """Centres of an ``n_centres`` policy whose targets CMA-ES searches (the swing-up half);
    the other ``n_centres // 2`` are anchored to the goal's LQR."""
    return n_centres - n_centres // 2


def _spread_std(system, rng: np.random.Generator) -> np.ndarray:
    """Per-coordinate spread of 30 random-control simplified-model rollouts."""
    D, F, H, u_max = system.state_dim, system.control_dim, system.horizon, system.u_max
    X0 = system.sample_initial_states(rng, 30)
    U = rng.uniform(-u_max, u_max, (30, H, F))
    model = simplified_model(system.simplified_step)
    xs = np.asarray(_trajectories(model, jnp.asarray(X0), jnp.asarray(U)))
    return xs.reshape(-1, D).std(0)


class SearchDraws(NamedTuple):
    """What the anchored search draws before its CMA-ES runs, in the order it draws them.

    Attributes:
        rng: the generator, advanced past these draws (the search goes on with it).
        fit: the goal's LQR and the states the goal centres fit.
        spread: per-coordinate spread of random-control simplified rollouts.
        starts: ``(n_starts, D)`` initial states the cost is averaged over: the mean, then draws.
        checks: ``(n_check + 1, D)`` held-out initial states of the success check.
    """

    rng: np.random.Generator
    fit: _GoalFit
    spread: np.ndarray
    starts: np.ndarray
    checks: np.ndarray


def search_draws(system, seed: int, n_starts: int = 16, n_check: int = 20) -> SearchDraws:
    """The draws of :func:`anchored_cma` with ``seed`` on ``system``, before its runs."""
    rng = np.random.default_rng(seed)
    fit = _GoalFit(system, rng)
    spread = _spread_std(system, rng)
    starts = np.vstack([system.init_mean, system.sample_initial_states(rng, n_starts - 1)])
    checks = np.vstack([system.init_mean, system.sample_initial_states(rng, n_check)])
    return SearchDraws(rng, fit, spread, starts, checks)


def _kernel(a: np.ndarray, b: np.ndarray, ls: np.ndarray) -> np.ndarray:
    """The RBF policy's kernel ``sf^2 exp(-|(a_i - b_j) / ls|^2 / 2)`` between feature rows."""
    return RBF_SIGNAL_STD**2 * np.exp(-0.5 * (((a[:, None] - b[None]) / ls) ** 2).sum(-1))


def _anchoring(fit: _GoalFit, centres: np.ndarray, ls: np.ndarray, n_goal: int, F: int):
    """The affine map ``t_s -> flat parameters`` for feature-space ``centres`` (M, P), the
    first ``n_goal`` of them anchored to ``fit``, and lengthscales ``ls`` (P,)."""
    M = len(centres)
    Phi = np.linalg.solve(
        _kernel(centres, centres, ls) + RBF_NOISE_STD**2 * np.eye(M),
        _kernel(fit.features, centres, ls).T,
    ).T
    Pg, Ps = Phi[:, :n_goal], Phi[:, n_goal:]
    WPg = Pg.T * fit.weights**2
    solve = np.linalg.solve(WPg @ Pg + 1e-4 * np.eye(n_goal), WPg)
    a, B = solve @ fit.pre_squash, solve @ Ps
    log_l = np.tile(np.log(ls), (F, 1))
    base = np.asarray(ravel_pytree(RBFParams(centres, np.zeros((M, F)), log_l))[0])
    first = centres.size  # the targets follow the centres in the flat layout

    def assemble(T):
        T = np.asarray(T, dtype=float).reshape(-1, M - n_goal, F)
        goal_targets = a[None] - np.einsum("gs,psf->pgf", B, T)
        out = np.tile(base, (len(T), 1))
        out[:, first : first + M * F] = np.concatenate([goal_targets, T], 1).reshape(len(T), -1)
        return out

    return assemble


def anchored_cma(
    system,
    policy: RBFPolicy,
    *,
    seed: int,
    sigma: float,
    popsize: int,
    generations: int,
    runs: int = 3,
    n_starts: int = 16,
    n_check: int = 20,
    cost=None,
    extension: int = 0,
    callback: Callable[[int, float], None] | None = None,
) -> InitialPolicy:
    """CMA-ES on the swing-up half of an LQR-anchored RBF policy (module docstring).

    ``runs`` independent CMA-ES runs (new spread centres each) share
    ``generations``; each minimises the summed saturating cost averaged
    over ``n_starts`` fixed initial states (the mean and draws from the
    initial distribution), from spread targets ``t_s ~ N(0, I)``. The result
    is the run whose policy passes ``system.is_success`` on the simplified
    model from the mean, then from most of ``n_check`` held-out initial
    states, then has the lowest cost; the other runs' policies are its
    ``others``. ``cost`` (a :class:`~simpilco.systems.spec.CostSpec`) replaces the
    system's in what CMA-ES minimises, not in the goal's LQR or the success check.

    With ``extension > 0``, while the best run's policy fails from the mean or from more
    than ``1 - EXTENSION_TARGET`` of the held-out starts, that run goes on (pycma's state
    kept) in steps of one run's share of ``generations``, up to ``extension`` generations
    more in all; the best run is chosen again after each step.
    """
    started = time.perf_counter()
    D, F, M = system.state_dim, system.control_dim, policy.n_centres
    n_spread = spread_centres(M)
    n_goal = M - n_spread
    if n_goal < 1:
        raise ValueError("the anchored search needs at least 2 policy centres")
    rng, fit, spread, starts, checks = search_draws(system, seed, n_starts, n_check)
    angles = tuple(system.angle_indices)
    plain = [i for i in range(D) if i not in angles]
    ls = np.concatenate([spread[plain], np.full(2 * len(angles), _ANGLE_LENGTHSCALE)])
    goal_features = np.asarray(features(jnp.asarray(fit.goal), angles))

    def structure():
        """New spread and goal centres, and the affine map from spread targets to parameters."""
        chosen = np.empty((0, D))
        while len(chosen) < n_spread:
            c = spread * rng.standard_normal((4 * n_spread, D))
            c[:, list(angles)] = rng.uniform(-np.pi, np.pi, (4 * n_spread, len(angles)))
            f = np.asarray(features(jnp.asarray(c), angles))
            near_goal = _kernel(f, goal_features[None], ls)[:, 0]
            chosen = np.vstack([chosen, c[near_goal < _REJECT_KERNEL]])
        near = fit.goal + _GOAL_CENTRE_STD * rng.standard_normal((n_goal, D))
        C = np.asarray(features(jnp.asarray(np.vstack([near, chosen[:n_spread]])), angles))
        return _anchoring(fit, C, ls, n_goal, F)

    model = simplified_model(system.simplified_step)

    def check(flat) -> list[bool]:
        return rollouts_succeed(model, system, policy, flat, checks)

    shift = [0]  # generations of the search before the advancing run's own

    def report(g, f):
        callback(shift[0] + g, f)

    runs_made: list[_Run] = []
    used = 0

    def advance(run: _Run, budget: int) -> int:
        shift[0] = used - run.generations
        return run.advance(budget, check)

    for k in range(runs):
        assemble = structure()
        budget = (generations - used) // (runs - k)
        if budget < 1:
            break
        search = CMARun(
            lambda Z, assemble=assemble: sampled_costs(
                model, system, policy, assemble(Z), starts, cost
            ),
            rng.standard_normal(n_spread * F),
            sigma=sigma,
            popsize=popsize,
            seed=int(rng.integers(1, 2**31 - 1)),
            callback=None if callback is None else report,
        )
        runs_made.append(_Run(search, assemble))
        used += advance(runs_made[-1], budget)
    step, limit = max(generations // runs, 1), used + extension
    best = min(runs_made, key=_Run.rank)
    while used < limit and best.short_of_target() and not best.search.finished:
        used += advance(best, min(step, limit - used))
        best = min(runs_made, key=_Run.rank)
    evaluations = sum(run.result.evaluations for run in runs_made)
    found = finish_search(system, policy, best.flat, started, used, evaluations, runs)
    return dataclasses.replace(found, others=tuple(r.flat for r in runs_made if r is not best))


@dataclasses.dataclass
class _Run:
    """One CMA-ES run of :func:`anchored_cma`: its search, its parameterisation (spread targets
    to flat parameters) and, after each step, its best policy and that policy's check."""

    search: CMARun
    assemble: Callable[[np.ndarray], np.ndarray]
    result: OptimisationResult | None = None
    flat: np.ndarray | None = None
    succeeded: tuple[bool, ...] = ()

    @property
    def generations(self) -> int:
        return 0 if self.result is None else self.result.iterations

    def advance(self, budget: int, check: Callable[[np.ndarray], list[bool]]) -> int:
        """``budget`` generations more, the best policy checked; the generations it ran."""
        before = self.generations
        self.result = self.search.advance(budget)
        self.flat = self.assemble(self.result.x[None])[0]
        self.succeeded = tuple(check(self.flat))
        return self.generations - before

    @property
    def held_out_share(self) -> float:
        """Share of the held-out starts (all but the mean, the first) that succeed."""
        return float(np.mean(self.succeeded[1:]))

    def rank(self) -> tuple[bool, float, float]:
        """The search's order: a success from the mean first, then the share of held-out
        starts that succeed, then the cost CMA-ES minimised (lower is better)."""
        return (not self.succeeded[0], -self.held_out_share, self.result.value)

    def short_of_target(self) -> bool:
        """Fails from the mean, or from more than ``1 - EXTENSION_TARGET`` of the held-out
        starts."""
        return not self.succeeded[0] or self.held_out_share < EXTENSION_TARGET
