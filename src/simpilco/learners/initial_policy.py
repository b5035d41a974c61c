"""The ``difference`` learner's first policy: CMA-ES on the simplified model alone.

Thesis sec. 3.3.1: the initial policy ``pi_initial`` minimises the
saturating cost of deterministic simplified-model rollouts; CMA-ES (pycma)
searches the RBF policy's parameters, a whole population per jitted,
vmapped call.

Two parameterisations of the search:

* **plain** (the thesis'): CMA-ES on every centre, target and lengthscale
  of the RBF policy, from PILCO's initialisation, on the rollout from the
  initial-state mean. Enough for the pendulums.
* **anchored** (used when the system declares ``goal_state``, the
  equilibrium its cost's target belongs to): half the centres sit near the
  goal and their targets are *not* searched. They are fitted, for every
  candidate, to the discrete-time LQR of the simplified model linearised at
  the goal, so every candidate balances once it is near the top; CMA-ES
  searches only the other centres' targets (the swing-up), on the cost
  averaged over a fixed set of initial states. On the cart-pole, plain
  CMA-ES found no policy that balances in 5 of 5 seeds; the anchored search
  found one in 5 of 5 (``docs/notes/cma-initial-policy-study.md``).

The anchored parameterisation, for targets ``t = [t_g; t_s]`` of the goal
and spread centres: the RBF policy's pre-squash control at features ``f``
is ``g(f) = k(f, C) (K + sn^2 I)^{-1} t = Phi(f) t`` (linear in ``t``).
With ``z*_j`` the inverse-squashed LQR control ``-K (x_j - x_goal)`` at
states ``x_j`` near the goal, weighted least squares gives

.. math::  t_g = (P_g^T W P_g + \\epsilon I)^{-1} P_g^T W (z^* - P_s t_s)
               = a - B t_s,

so a candidate ``t_s`` determines the whole policy.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
from jax.flatten_util import ravel_pytree

from simpilco.engine import RBFParams, RBFPolicy, SaturatingCost, cost
from simpilco.engine.policies import RBF_NOISE_STD, RBF_SIGNAL_STD, squash
from simpilco.engine.residual import simplified_model
from simpilco.engine.trig import features
from simpilco.learners.optimisers import cmaes
from simpilco.learners.residual import batched_step
from simpilco.systems.integrate import open_loop_trajectory
from simpilco.systems.rollout import Rollout

__all__ = [
    "InitialPolicy",
    "anchored_cma",
    "finish_search",
    "plain_cma",
    "rollouts_from",
    "sampled_costs",
    "simplified_rollout",
    "unravel_flat",
]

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
    """

    theta: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    cost: float
    generations: int
    evaluations: int
    runs: int
    seconds: float


def simplified_rollout(system, policy: RBFPolicy, params: RBFParams, x0):
    """Deterministic simplified-model rollout: states ``(H+1, D)``, controls ``(H, F)``."""
    return _rollout(system.simplified_step, policy, params, x0, system.horizon)


def _rollout(model, policy, params, x0, horizon: int):
    """:func:`simplified_rollout` of the one-step model ``model(x, u)``."""

    def body(x, _):
        u = policy(params, x)
        nxt = model(x, u)
        return nxt, (nxt, u)

    _, (xs, us) = jax.lax.scan(body, x0, None, length=horizon)
    return jnp.concatenate([x0[None], xs]), us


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
        states = jax.vmap(lambda x0: _rollout(model, policy, params, x0, horizon)[0])(starts)
        return cost(saturating, states[:, 1:], angles).sum(-1).mean()

    return jax.vmap(one)(flats)


@partial(jax.jit, static_argnames=("policy", "horizon"))
def rollouts_from(model, policy, flat, starts, horizon):
    """States ``(S, H+1, D)`` and controls ``(S, H, F)`` of one flat policy from each start."""
    params = unravel_flat(policy)(flat)
    return jax.vmap(lambda x0: _rollout(model, policy, params, x0, horizon))(starts)


@jax.jit
def _jacobians(model, x, u):
    """``(df/dx, df/du)`` of the model at ``(x, u)``."""
    return jax.jacobian(model, argnums=(0, 1))(x, u)


@jax.jit
def _trajectories(model, x0s, controls):
    """States ``(N, H+1, D)`` of the model from ``x0s`` (N, D) under ``controls`` (N, H, F)."""
    return jax.vmap(partial(open_loop_trajectory, model))(x0s, controls)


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
        Q = np.asarray(jax.hessian(lambda x: cost(sat, x[None], tuple(self.angles))[0])(goal))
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


def _spread_std(system, rng: np.random.Generator) -> np.ndarray:
    """Per-coordinate spread of 30 random-control simplified-model rollouts."""
    D, F, H, u_max = system.state_dim, system.control_dim, system.horizon, system.u_max
    X0 = system.sample_initial_states(rng, 30)
    U = rng.uniform(-u_max, u_max, (30, H, F))
    model = simplified_model(system.simplified_step)
    xs = np.asarray(_trajectories(model, jnp.asarray(X0), jnp.asarray(U)))
    return xs.reshape(-1, D).std(0)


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
    callback: Callable[[int, float], None] | None = None,
) -> InitialPolicy:
    """CMA-ES on the swing-up half of an LQR-anchored RBF policy (module docstring).

    ``runs`` independent CMA-ES runs (new spread centres each) share
    ``generations``; each minimises the summed saturating cost averaged
    over ``n_starts`` fixed initial states (the mean and draws from the
    initial distribution). The result is the run whose policy passes
    ``system.is_success`` on the simplified model from the mean, then from
    most of ``n_check`` held-out initial states, then has the lowest cost.
    """
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    D, F, M = system.state_dim, system.control_dim, policy.n_centres
    n_goal = M // 2
    n_spread = M - n_goal
    if n_goal < 1:
        raise ValueError("the anchored search needs at least 2 policy centres")
    angles = tuple(system.angle_indices)
    plain = [i for i in range(D) if i not in angles]
    fit = _GoalFit(system, rng)
    spread = _spread_std(system, rng)
    ls = np.concatenate([spread[plain], np.full(2 * len(angles), _ANGLE_LENGTHSCALE)])
    goal_features = np.asarray(features(jnp.asarray(fit.goal), angles))

    def kernel(a, b):
        return RBF_SIGNAL_STD**2 * np.exp(-0.5 * (((a[:, None] - b[None]) / ls) ** 2).sum(-1))

    def structure():
        """Centres, and the affine map from spread targets to flat parameters."""
        chosen = np.empty((0, D))
        while len(chosen) < n_spread:
            c = spread * rng.standard_normal((4 * n_spread, D))
            c[:, list(angles)] = rng.uniform(-np.pi, np.pi, (4 * n_spread, len(angles)))
            far = kernel(np.asarray(features(jnp.asarray(c), angles)), goal_features[None])
            chosen = np.vstack([chosen, c[far[:, 0] < _REJECT_KERNEL]])
        near = fit.goal + _GOAL_CENTRE_STD * rng.standard_normal((n_goal, D))
        C = np.asarray(features(jnp.asarray(np.vstack([near, chosen[:n_spread]])), angles))
        Phi = np.linalg.solve(
            kernel(C, C) + RBF_NOISE_STD**2 * np.eye(M), kernel(fit.features, C).T
        ).T
        Pg, Ps = Phi[:, :n_goal], Phi[:, n_goal:]
        WPg = Pg.T * fit.weights**2
        solve = np.linalg.solve(WPg @ Pg + 1e-4 * np.eye(n_goal), WPg)
        a, B = solve @ fit.pre_squash, solve @ Ps
        log_l = np.tile(np.log(ls), (F, 1))
        base = np.asarray(ravel_pytree(RBFParams(C, np.zeros((M, F)), log_l))[0])
        first = C.size  # the targets follow the centres in the flat layout

        def assemble(T):
            T = np.asarray(T, dtype=float).reshape(-1, n_spread, F)
            goal_targets = a[None] - np.einsum("gs,psf->pgf", B, T)
            out = np.tile(base, (len(T), 1))
            out[:, first : first + M * F] = np.concatenate([goal_targets, T], 1).reshape(len(T), -1)
            return out

        return assemble

    starts = np.vstack([system.init_mean, system.sample_initial_states(rng, n_starts - 1)])
    checks = np.vstack([system.init_mean, system.sample_initial_states(rng, n_check)])
    sat = SaturatingCost.from_spec(system.cost)
    model = simplified_model(system.simplified_step)

    def batch(flats):
        return _mean_costs(model, policy, flats, jnp.asarray(starts), sat, system.horizon, angles)

    def check(flat, x0s):
        return rollouts_from(model, policy, flat, x0s, system.horizon)

    times = system.dt * np.arange(system.horizon + 1)
    best_key, best_flat = None, None
    used = evaluations = 0
    for run in range(runs):
        assemble = structure()
        budget = (generations - used) // (runs - run)
        if budget < 1:
            break
        result = cmaes(
            lambda Z, assemble=assemble: np.asarray(batch(jnp.asarray(assemble(Z)))),
            rng.standard_normal(n_spread * F),
            sigma=sigma,
            popsize=popsize,
            max_generations=budget,
            seed=int(rng.integers(1, 2**31 - 1)),
            callback=None if callback is None else lambda g, f, o=used: callback(o + g, f),
        )
        used += result.iterations
        evaluations += result.evaluations
        flat = assemble(result.x[None])[0]
        xs, us = (np.asarray(a) for a in check(jnp.asarray(flat), jnp.asarray(checks)))
        ok = [system.is_success(Rollout(xs[i], us[i], times)) for i in range(len(checks))]
        key = (not ok[0], -float(np.mean(ok[1:])), result.value)
        if best_key is None or key < best_key:
            best_key, best_flat = key, flat
    return finish_search(system, policy, best_flat, started, used, evaluations, runs)


def sampled_costs(model, system, policy: RBFPolicy, flats, starts) -> np.ndarray:
    """``(P,)`` summed saturating cost of each flat policy, averaged over deterministic rollouts
    of the one-step ``model`` (a :func:`~simpilco.engine.residual.simplified_model`) from
    each of ``starts`` ``(S, D)``: a Monte Carlo estimate of ``J`` when the starts are
    drawn from ``N(mu_0, S_0)``."""
    sat, angles = SaturatingCost.from_spec(system.cost), tuple(system.angle_indices)
    flats = jnp.asarray(np.atleast_2d(flats))
    values = _mean_costs(model, policy, flats, jnp.asarray(starts), sat, system.horizon, angles)
    return np.asarray(values)
