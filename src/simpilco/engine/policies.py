"""Policies and their moments for a Gaussian state: RBF and linear, sine-squashed.

A policy maps a state ``x`` to a control in ``[-u_max, u_max]`` in three
stages: features ``f(x) = [x without angles, sin(angles), cos(angles)]``,
a pre-squash control ``z = g(f)`` and the squashing (thesis eq. 4.2)

.. math::  \\sigma(z) = u_{max} \\frac{9 \\sin z + \\sin 3z}{8}.

* RBF (PILCO's controller, ``conGauss``/``gp2``): ``g`` is the posterior mean
  of a GP with signal variance 1 and noise standard deviation 0.01 whose
  pseudo-inputs are the centres ``c_i`` and pseudo-targets ``t_i``:
  ``g_a(f) = sum_i beta_ai k_a(c_i, f)``, ``beta_a = (K_a + 0.01^2 I)^{-1} t_a``.
  Its moments come from :func:`~simpilco.engine.moment_matching.gp_mean_moments`.
* Linear: ``g(f) = W f + b``, whose moments are exact.

Moments of the squashing are exact (:func:`squash_moments`). Every
``moments`` method returns a :class:`MomentMatch` whose coefficient ``V``
is with respect to the raw state, so ``Cov[x, u] = S V``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import cho_factor, cho_solve

from simpilco.engine.gaussian import MomentMatch, chain, symmetrise
from simpilco.engine.moment_matching import gp_mean_moments
from simpilco.engine.trig import feature_indices, feature_moments, features, sin_moments

__all__ = [
    "Policy",
    "RBFParams",
    "LinearParams",
    "RBFPolicy",
    "LinearPolicy",
    "squash",
    "squash_moments",
]

RBF_SIGNAL_STD = 1.0
"""Fixed signal standard deviation of the RBF policy's GP (PILCO default)."""
RBF_NOISE_STD = 0.01
"""Fixed noise standard deviation of the RBF policy's GP (PILCO default)."""


class Policy(Protocol):
    """What propagation and deterministic rollouts ask of a policy: a static (hashable)
    description whose parameters ``theta`` are a pytree, the moments of its control
    ``u = pi_theta(x)`` for a Gaussian state ``x ~ N(m, S)`` (mean, covariance and the
    coefficient ``V`` with ``Cov[x, u] = S V``), and its control at a given state."""

    @property
    def control_dim(self) -> int:
        """Number of controls ``F``."""
        ...

    def prepare(self, params: Any) -> Any:
        """The parameters with whatever does not depend on the state precomputed."""
        ...

    def moments_prepared(self, prepared: Any, mean: jnp.ndarray, cov: jnp.ndarray) -> MomentMatch:
        """:class:`MomentMatch` of the control at ``N(mean, cov)`` for :meth:`prepare`-d
        parameters."""
        ...

    def control_prepared(self, prepared: Any, state: jnp.ndarray) -> jnp.ndarray:
        """The control ``(F,)`` at a deterministic state ``(D,)`` for :meth:`prepare`-d
        parameters (a rollout prepares once and calls this at every step)."""
        ...


def squash(z: jnp.ndarray, u_max: float) -> jnp.ndarray:
    """``u_max (9 sin z + sin 3z) / 8`` (thesis eq. 4.2)."""
    return u_max * (9.0 * jnp.sin(z) + jnp.sin(3.0 * z)) / 8.0


def squash_moments(mean: jnp.ndarray, cov: jnp.ndarray, u_max: float) -> MomentMatch:
    """Exact moments of :func:`squash` applied elementwise to ``z ~ N(mean, cov)``.

    ``u = G y`` with ``y = [sin z, sin 3z]`` and ``G = u_max [9/8 I, 1/8 I]``;
    the moments of ``y`` come from :func:`~simpilco.engine.trig.sin_moments`.
    """
    F = mean.shape[0]
    eye = jnp.eye(F, dtype=mean.dtype)
    y = sin_moments(mean, cov, jnp.concatenate([eye, 3.0 * eye]), jnp.zeros(2 * F))
    G = u_max * jnp.concatenate([9.0 / 8.0 * eye, 1.0 / 8.0 * eye], axis=1)
    return MomentMatch(G @ y.mean, symmetrise(G @ y.cov @ G.T), y.input_output @ G.T)


class RBFParams(NamedTuple):
    """Parameters of :class:`RBFPolicy` (a pytree).

    Attributes:
        centres: ``(N, P)`` pseudo-inputs in feature space.
        targets: ``(N, F)`` pseudo-targets (pre-squash controls).
        log_lengthscales: ``(F, P)``.
    """

    centres: jnp.ndarray
    targets: jnp.ndarray
    log_lengthscales: jnp.ndarray


class LinearParams(NamedTuple):
    """Parameters of :class:`LinearPolicy`: ``weight (F, P)``, ``bias (F,)``."""

    weight: jnp.ndarray
    bias: jnp.ndarray


def _rbf_beta(params: RBFParams) -> jnp.ndarray:
    """``(F, N)`` weights ``(K_a + sn^2 I)^{-1} t_a`` of the policy's GP, by Cholesky
    factorisation (``K_a + sn^2 I`` is symmetric positive definite: ``sn^2 = 10^-4``)."""

    def one(log_l, t):
        c = params.centres * jnp.exp(-log_l)
        sq = (c * c).sum(1)
        d = jnp.maximum(sq[:, None] + sq[None, :] - 2.0 * c @ c.T, 0.0)
        K = RBF_SIGNAL_STD**2 * jnp.exp(-0.5 * d) + RBF_NOISE_STD**2 * jnp.eye(c.shape[0])
        return cho_solve(cho_factor(K, lower=True), t)

    return jax.vmap(one, in_axes=(0, 1))(params.log_lengthscales, params.targets)


@dataclass(frozen=True)
class _Policy:
    """Shared static description: dimensions, angle coordinates, bound."""

    state_dim: int
    control_dim: int
    u_max: float
    angle_indices: tuple[int, ...] = field(default_factory=tuple)

    @property
    def feature_dim(self) -> int:
        """Number of features ``P`` (each angle becomes two)."""
        return len(feature_indices(self.state_dim, self.angle_indices))

    def _finish(self, feats: MomentMatch, pre: MomentMatch) -> MomentMatch:
        u = squash_moments(pre.mean, pre.cov, self.u_max)
        return chain(chain(feats, pre), u)


@dataclass(frozen=True)
class RBFPolicy(_Policy):
    """PILCO's RBF controller with sine squashing (static description, hashable).

    Attributes:
        n_centres: number of basis functions ``N`` (PILCO's cart-pole,
            ``settings_cp.m``: 100).
    """

    n_centres: int = 10

    @classmethod
    def for_system(cls, system, n_centres: int) -> RBFPolicy:
        """The policy of ``system``: its state and control sizes, bound and angles."""
        return cls(
            state_dim=system.state_dim,
            control_dim=system.control_dim,
            u_max=float(system.u_max),
            angle_indices=tuple(system.angle_indices),
            n_centres=n_centres,
        )

    def init_params(self, seed: int, state_mean, state_cov) -> RBFParams:
        """PILCO's initialisation: centres are features of states drawn from
        ``N(state_mean, state_cov)``, targets are ``0.1 N(0, 1)``, lengthscales 1."""
        rng = np.random.default_rng(seed)
        states = rng.multivariate_normal(
            np.asarray(state_mean), np.asarray(state_cov), self.n_centres
        )
        centres = features(jnp.asarray(states), self.angle_indices)
        targets = 0.1 * rng.standard_normal((self.n_centres, self.control_dim))
        log_l = jnp.zeros((self.control_dim, self.feature_dim))
        return RBFParams(centres, jnp.asarray(targets), log_l)

    def pre_squash(self, params: RBFParams, state: jnp.ndarray) -> jnp.ndarray:
        """Pre-squash control ``g(f(x))`` at a deterministic state ``(D,)``."""
        return self._pre_squash_prepared(self.prepare(params), state)

    def _pre_squash_prepared(self, prepared: RBFParams, state: jnp.ndarray) -> jnp.ndarray:
        """``g_a(f(x)) = sum_i k_a(f(x), c_i) beta_ai`` with ``beta = prepared.targets`` (N, F).

        With ``s_a = exp(-log_lengthscales_a)`` the squared distance is expanded as
        ``|s_a (c_i - f)|^2 = |s_a c_i|^2 + |s_a f|^2 - 2 (s_a c_i) . (s_a f)`` (clamped at
        0): one product of the ``(N, P)`` scaled centres with the scaled features instead of
        an ``(N, P)`` difference per state. In a CMA-ES population's 640 cart-pole rollouts the
        policy then costs about 1 ms instead of 17 (``docs/notes/iteration-cost.md``, section
        12).
        """
        f = features(state, self.angle_indices)
        scale = jnp.exp(-prepared.log_lengthscales)  # (F, P)
        centres = prepared.centres[None, :, :] * scale[:, None, :]  # (F, N, P)
        point = f[None, :] * scale  # (F, P)
        cross = jnp.einsum("anp,ap->an", centres, point)
        sq = (centres * centres).sum(-1) + (point * point).sum(-1)[:, None] - 2.0 * cross
        k = RBF_SIGNAL_STD**2 * jnp.exp(-0.5 * jnp.maximum(sq, 0.0))  # (F, N)
        return (k * prepared.targets.T).sum(1)

    def __call__(self, params: RBFParams, state: jnp.ndarray) -> jnp.ndarray:
        """Control ``(F,)`` at a deterministic state ``(D,)``."""
        return self.control_prepared(self.prepare(params), state)

    def control_prepared(self, prepared: RBFParams, state: jnp.ndarray) -> jnp.ndarray:
        """:meth:`__call__` for parameters from :meth:`prepare` (no ``N x N`` solve)."""
        return squash(self._pre_squash_prepared(prepared, state), self.u_max)

    def prepare(self, params: RBFParams) -> RBFParams:
        """Parameters with the targets replaced by the weights ``beta`` (``(N, F)``).

        The weights do not depend on the state: propagation computes them
        once per horizon and calls :meth:`moments_prepared` at every step.
        """
        return params._replace(targets=_rbf_beta(params).T)

    def moments(self, params: RBFParams, mean: jnp.ndarray, cov: jnp.ndarray) -> MomentMatch:
        """Moments of the control for ``x ~ N(mean, cov)``; ``V`` w.r.t. ``x``."""
        return self.moments_prepared(self.prepare(params), mean, cov)

    def moments_prepared(self, prepared: RBFParams, mean, cov) -> MomentMatch:
        """:meth:`moments` for parameters from :meth:`prepare`."""
        feats = feature_moments(mean, cov, self.angle_indices)
        log_sf = jnp.full(self.control_dim, jnp.log(RBF_SIGNAL_STD))
        pre = gp_mean_moments(
            prepared.centres,
            prepared.targets.T,
            prepared.log_lengthscales,
            log_sf,
            feats.mean,
            feats.cov,
        )
        return self._finish(feats, pre)


@dataclass(frozen=True)
class LinearPolicy(_Policy):
    """Linear controller ``sigma(W f(x) + b)`` (static description, hashable)."""

    def init_params(self, seed: int, state_mean=None, state_cov=None) -> LinearParams:
        """Small random weights ``0.1 N(0, 1)``, zero bias."""
        rng = np.random.default_rng(seed)
        w = 0.1 * rng.standard_normal((self.control_dim, self.feature_dim))
        return LinearParams(jnp.asarray(w), jnp.zeros(self.control_dim))

    def pre_squash(self, params: LinearParams, state: jnp.ndarray) -> jnp.ndarray:
        """Pre-squash control ``W f(x) + b`` at a deterministic state."""
        return params.weight @ features(state, self.angle_indices) + params.bias

    def __call__(self, params: LinearParams, state: jnp.ndarray) -> jnp.ndarray:
        """Control ``(F,)`` at a deterministic state ``(D,)``."""
        return squash(self.pre_squash(params, state), self.u_max)

    def prepare(self, params: LinearParams) -> LinearParams:
        """Nothing to precompute for a linear policy."""
        return params

    def control_prepared(self, prepared: LinearParams, state: jnp.ndarray) -> jnp.ndarray:
        """Same as :meth:`__call__`."""
        return self(prepared, state)

    def moments_prepared(self, prepared: LinearParams, mean, cov) -> MomentMatch:
        """Same as :meth:`moments`."""
        return self.moments(prepared, mean, cov)

    def moments(self, params: LinearParams, mean: jnp.ndarray, cov: jnp.ndarray) -> MomentMatch:
        """Moments of the control for ``x ~ N(mean, cov)``; ``V`` w.r.t. ``x``."""
        feats = feature_moments(mean, cov, self.angle_indices)
        W = params.weight
        pre = MomentMatch(W @ feats.mean + params.bias, symmetrise(W @ feats.cov @ W.T), W.T)
        return self._finish(feats, pre)
