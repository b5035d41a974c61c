"""Saturating cost on the tip position and its expectation under a Gaussian state.

The cost of a state is (PILCO's ``lossSat.m``, Deisenroth & Rasmussen 2011; thesis eq. 4.1)

.. math::  c(x) = 1 - \\exp\\big(-\\|d(x) - d^*\\|^2 / (2 w^2)\\big),

with ``d(x) = T z(x)`` the tip position, a linear map ``T`` of the
augmented state ``z = [x, sin(x_angles), cos(x_angles)]``. For a Gaussian
``z ~ N(mu, Sigma)``, ``d`` is Gaussian with ``m = T mu``,
``C = T Sigma T^T``, and with ``W = I / w^2``

.. math::  E[c] = 1 - |I + C W|^{-1/2}
           \\exp\\big(-\\tfrac12 (m - d^*)^T W (I + C W)^{-1} (m - d^*)\\big),

exact for Gaussian ``z``. For a Gaussian *state*, ``z`` is first
moment-matched by :func:`~simpilco.engine.trig.augment_angles`, as PILCO does.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from simpilco.engine.trig import augment_angles

__all__ = ["SaturatingCost", "expected_cost_augmented", "expected_cost", "cost"]


class SaturatingCost(NamedTuple):
    """Cost parameters (a pytree).

    Attributes:
        tip_matrix: ``(T, D + 2A)`` map from the augmented state to the tip (``T = 2``; a
            further row adds its term to the squared distance, e.g. a velocity a search
            also pays for).
        target: ``(T,)`` target tip position ``d*``.
        width: scalar ``w``.
    """

    tip_matrix: jnp.ndarray
    target: jnp.ndarray
    width: jnp.ndarray

    @classmethod
    def from_spec(cls, spec) -> SaturatingCost:
        """The cost of anything with ``tip_matrix``, ``target`` and ``width`` (a
        system's :class:`~simpilco.systems.spec.CostSpec`), as float arrays."""
        return cls(
            jnp.asarray(spec.tip_matrix, dtype=float),
            jnp.asarray(spec.target, dtype=float),
            jnp.asarray(spec.width, dtype=float),
        )


def expected_cost_augmented(c: SaturatingCost, mean_z: jnp.ndarray, cov_z: jnp.ndarray):
    """``E[c]`` for an augmented state ``z ~ N(mean_z, cov_z)`` (closed form above)."""
    T = c.tip_matrix
    m = T @ mean_z - c.target
    C = T @ cov_z @ T.T
    W = jnp.eye(m.shape[0]) / c.width**2
    A = jnp.eye(m.shape[0]) + C @ W
    quad = m @ W @ jnp.linalg.solve(A, m)
    return 1.0 - jnp.exp(-0.5 * quad) / jnp.sqrt(jnp.linalg.det(A))


def expected_cost(
    c: SaturatingCost, mean: jnp.ndarray, cov: jnp.ndarray, angles: Sequence[int]
) -> jnp.ndarray:
    """``E[c(x)]`` for a state ``x ~ N(mean, cov)`` via the trigonometric augmentation."""
    z = augment_angles(mean, cov, angles)
    return expected_cost_augmented(c, z.mean, z.cov)


def cost(c: SaturatingCost, states: jnp.ndarray, angles: Sequence[int]) -> jnp.ndarray:
    """Cost of deterministic states ``(..., D)`` (one compiled program per shape and ``angles``)."""
    return _cost(c, jnp.asarray(states), tuple(angles))


@partial(jax.jit, static_argnums=2)
def _cost(c: SaturatingCost, states: jnp.ndarray, angles: tuple[int, ...]) -> jnp.ndarray:
    if angles:
        a = states[..., list(angles)]
        z = jnp.concatenate([states, jnp.sin(a), jnp.cos(a)], axis=-1)
    else:
        z = states
    d = z @ c.tip_matrix.T - c.target
    return 1.0 - jnp.exp(-0.5 * (d * d).sum(-1) / c.width**2)
