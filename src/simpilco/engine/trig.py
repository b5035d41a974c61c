"""Exact moments of sines of a Gaussian vector, and angle augmentation.

For ``x ~ N(m, S)`` and ``y_k = sin(a_k^T x + b_k)`` let ``mu = A m + b`` and
``C = A S A^T`` (``c_k = C_kk``). Because ``E[exp(i w)] = exp(i E[w] -
var[w] / 2)`` for a Gaussian scalar ``w``,

.. math::

    E[y_k] &= e^{-c_k/2} \\sin \\mu_k, \\\\
    E[y_k y_l] &= \\tfrac12 \\big[ e^{-(c_k + c_l - 2 C_{kl})/2} \\cos(\\mu_k - \\mu_l)
                 - e^{-(c_k + c_l + 2 C_{kl})/2} \\cos(\\mu_k + \\mu_l) \\big], \\\\
    \\mathrm{Cov}[x, y_k] &= S a_k \\, e^{-c_k/2} \\cos \\mu_k
        \\quad \\text{(Stein's lemma)},

all exact. Cosines are sines with phase ``pi/2``. This one formula gives
PILCO's trigonometric augmentation ``gTrig`` (Deisenroth 2010, thesis
App. A.1) and the moments of the sine squashing ``gSin``
(:func:`simpilco.engine.policies.squash_moments`).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp

from simpilco.engine.gaussian import MomentMatch, select, symmetrise
from simpilco.sincos import sincos

__all__ = [
    "sin_moments",
    "augment_angles",
    "augmented_size",
    "feature_indices",
    "feature_moments",
    "features",
]


def sin_moments(
    mean: jnp.ndarray, cov: jnp.ndarray, A: jnp.ndarray, phase: jnp.ndarray
) -> MomentMatch:
    """Moments of ``y = sin(A x + phase)`` for ``x ~ N(mean, cov)``.

    Args:
        mean: ``(D,)`` input mean.
        cov: ``(D, D)`` input covariance.
        A: ``(K, D)`` frequencies.
        phase: ``(K,)`` phases.

    Returns:
        ``MomentMatch`` with ``(K,)`` mean, ``(K, K)`` covariance and
        ``(D, K)`` input-output coefficient ``A^T diag(e^{-c/2} cos mu)``.
    """
    mu = A @ mean + phase
    C = A @ cov @ A.T
    c = jnp.diag(C)
    decay = jnp.exp(-0.5 * c)
    m_y = decay * jnp.sin(mu)
    c_sum = c[:, None] + c[None, :]
    e_minus = jnp.exp(-0.5 * (c_sum - 2.0 * C)) * jnp.cos(mu[:, None] - mu[None, :])
    e_plus = jnp.exp(-0.5 * (c_sum + 2.0 * C)) * jnp.cos(mu[:, None] + mu[None, :])
    cov_y = 0.5 * (e_minus - e_plus) - jnp.outer(m_y, m_y)
    io = A.T * (decay * jnp.cos(mu))[None, :]
    return MomentMatch(m_y, symmetrise(cov_y), io)


def augmented_size(dim: int, angles: Sequence[int]) -> int:
    """Length of ``[x, sin(x_angles), cos(x_angles)]``."""
    return dim + 2 * len(angles)


def augment_angles(mean: jnp.ndarray, cov: jnp.ndarray, angles: Sequence[int]) -> MomentMatch:
    """Moments of ``z = [x, sin(x[angles]), cos(x[angles])]`` for ``x ~ N(mean, cov)``.

    The sines and cosines are moment-matched exactly; ``x`` is kept as it
    is, so the first ``D`` entries of ``z`` are the input itself.

    Args:
        mean: ``(D,)`` mean of ``x``.
        cov: ``(D, D)`` covariance of ``x``.
        angles: indices of the angle coordinates (static).

    Returns:
        ``MomentMatch`` over ``z`` with ``V = [I, V_trig]`` (``(D, D + 2A)``),
        so that ``Cov[x, z] = cov @ V``.
    """
    angles = tuple(angles)
    D = mean.shape[0]
    eye = jnp.eye(D, dtype=mean.dtype)
    if not angles:
        return MomentMatch(mean, cov, eye)
    n = len(angles)
    rows = eye[jnp.array(angles)]
    A = jnp.concatenate([rows, rows])
    phase = jnp.concatenate([jnp.zeros(n), jnp.full(n, 0.5 * jnp.pi)]).astype(mean.dtype)
    trig = sin_moments(mean, cov, A, phase)
    cross_xy = cov @ trig.input_output
    z_mean = jnp.concatenate([mean, trig.mean])
    z_cov = jnp.block([[cov, cross_xy], [cross_xy.T, trig.cov]])
    io = jnp.concatenate([eye, trig.input_output], axis=1)
    return MomentMatch(z_mean, symmetrise(z_cov), io)


def feature_indices(dim: int, angles: Sequence[int]) -> tuple[int, ...]:
    """Indices into ``[x, sin(x[angles]), cos(x[angles])]`` that form the features.

    The features replace every angle by its sine and cosine:
    ``[x without angles, sin(x[angles]), cos(x[angles])]``.
    """
    angles = tuple(angles)
    kept = tuple(i for i in range(dim) if i not in angles)
    return kept + tuple(range(dim, dim + 2 * len(angles)))


def feature_moments(mean: jnp.ndarray, cov: jnp.ndarray, angles: Sequence[int]) -> MomentMatch:
    """Moments of the features of :func:`feature_indices` (``V`` w.r.t. ``x``)."""
    return select(augment_angles(mean, cov, angles), feature_indices(mean.shape[0], angles))


def features(x: jnp.ndarray, angles: Sequence[int]) -> jnp.ndarray:
    """Deterministic features ``[x without angles, sin, cos]`` of points ``x`` (``(..., D)``).

    One compiled program per shape and ``angles``, so that a call on NumPy
    arrays outside a trace is one dispatch, not one compilation per operation.
    """
    return _features(jnp.asarray(x), tuple(angles))


def _take(x: jnp.ndarray, indices: Sequence[int]) -> jnp.ndarray:
    """``x[..., indices]`` for static ``indices``: one slice for each run of consecutive
    indices, concatenated.

    Indexing with an index list is a gather, which XLA's CPU backend does not fuse with
    the arithmetic around it; slices it does. The values are the same. In a population's
    rollouts on ``residual``'s corrected cart-pole (the fitted force's features at every
    RK4 stage) the gathers were about a third of the scoring.
    """
    runs: list[list[int]] = []
    for i in indices:
        if runs and i == runs[-1][1]:
            runs[-1][1] += 1
        else:
            runs.append([i, i + 1])
    parts = [x[..., a:b] for a, b in runs]
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts, axis=-1)


@partial(jax.jit, static_argnums=1)
def _features(x: jnp.ndarray, angles: tuple[int, ...]) -> jnp.ndarray:
    D = x.shape[-1]
    if not angles:
        return x
    sine, cosine = sincos(_take(x, angles))
    z = jnp.concatenate([x, sine, cosine], axis=-1)
    return _take(z, feature_indices(D, angles))
