"""Gaussian distributions and the result record of a moment-matched map.

Every nonlinear map ``y = h(x)`` that the engine pushes a Gaussian
``x ~ N(m, S)`` through returns a :class:`MomentMatch`: the mean and
covariance of ``y`` and the *input-output coefficient* ``V`` defined by

.. math::  \\mathrm{Cov}[x, y] = S V,

the form PILCO's MATLAB code uses (``V = inv(s) * cov(x, y)``). Storing
``V`` instead of the cross-covariance lets maps be chained without
inverting ``S``: if ``x`` is itself a map of an earlier variable ``s``
with ``Cov[s, x] = C``, the usual Gaussian approximation of the joint
gives ``Cov[s, y] ~= C V``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

__all__ = ["Gaussian", "MomentMatch", "symmetrise", "select", "chain"]


class Gaussian(NamedTuple):
    """A multivariate normal ``N(mean, cov)``; a JAX pytree.

    Attributes:
        mean: ``(D,)`` mean vector.
        cov: ``(D, D)`` covariance matrix.
    """

    mean: jnp.ndarray
    cov: jnp.ndarray


class MomentMatch(NamedTuple):
    """Moments of ``y = h(x)`` for a Gaussian input ``x ~ N(m, S)``.

    Attributes:
        mean: ``(E,)`` mean of ``y``.
        cov: ``(E, E)`` covariance of ``y``.
        input_output: ``(D, E)`` matrix ``V`` with ``Cov[x, y] = S V``.
    """

    mean: jnp.ndarray
    cov: jnp.ndarray
    input_output: jnp.ndarray


def symmetrise(a: jnp.ndarray) -> jnp.ndarray:
    """Return ``(a + a^T) / 2``: removes round-off asymmetry of a covariance."""
    return 0.5 * (a + a.T)


def select(mm: MomentMatch, indices) -> MomentMatch:
    """Keep the output entries ``indices`` of a moment-matched map."""
    idx = jnp.asarray(indices)
    return MomentMatch(mm.mean[idx], mm.cov[idx][:, idx], mm.input_output[:, idx])


def chain(first: MomentMatch, second: MomentMatch) -> MomentMatch:
    """Compose ``x -> y`` (``first``) and ``y -> z`` (``second``) into ``x -> z``.

    The moments of ``z`` are ``second``'s; the coefficient becomes
    ``V_xz = V_xy V_yz``, i.e. ``Cov[x, z] ~= Cov[x, y] S_y^{-1} Cov[y, z]``,
    exact when ``y`` is linear in ``x`` and PILCO's approximation otherwise.
    """
    return MomentMatch(second.mean, second.cov, first.input_output @ second.input_output)
