"""``simpilco.sincos`` against the C library's ``sin`` and ``cos``, and its derivatives."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.sincos import sincos

_sincos = jax.jit(sincos)


def _ulps(value: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``|value - truth|`` in units of the last place of ``truth``."""
    return np.abs(value - truth) / np.spacing(np.maximum(np.abs(truth), np.finfo(float).tiny))


@pytest.mark.parametrize("scale", [1.0, 10.0, 1e3, 1.6e6])
def test_within_one_ulp_of_the_c_library(scale):
    x = np.random.default_rng(0).uniform(-scale, scale, 100_000)
    sine, cosine = (np.asarray(a) for a in _sincos(x))
    assert _ulps(sine, np.sin(x)).max() <= 1.0
    assert _ulps(cosine, np.cos(x)).max() <= 1.0


def test_absolute_error_beyond_the_exact_reduction():
    """Above ``2^20 pi / 2`` the products ``n P_k`` round: the error is absolute, not in ulps."""
    x = np.random.default_rng(2).uniform(1.6e6, 1e9, 100_000)
    x *= np.where(np.arange(x.size) % 2, 1.0, -1.0)
    sine, cosine = (np.asarray(a) for a in _sincos(x))
    assert np.abs(sine - np.sin(x)).max() <= 2.3e-16
    assert np.abs(cosine - np.cos(x)).max() <= 2.3e-16


def test_near_multiples_of_half_pi_where_the_reduction_cancels():
    """The float64 nearest ``k pi / 2`` and its neighbours: sin or cos is about 1e-16 there,
    so an argument reduction that keeps only 53 bits of ``pi / 2`` loses every digit."""
    k = np.concatenate([np.arange(1, 2000), np.geomspace(2e3, 1e6, 500).round()])
    x = k * (np.pi / 2)
    x = np.concatenate([x, np.nextafter(x, np.inf), np.nextafter(x, -np.inf)])
    sine, cosine = (np.asarray(a) for a in _sincos(x))
    assert _ulps(sine, np.sin(x)).max() <= 1.0
    assert _ulps(cosine, np.cos(x)).max() <= 1.0


def test_quadrants_signs_and_small_arguments():
    x = np.array([0.0, 1e-300, -1e-20, 0.5, np.pi / 4, 3 * np.pi / 4, np.pi, -np.pi, 4.0, -2.5])
    sine, cosine = (np.asarray(a) for a in _sincos(x))
    np.testing.assert_allclose(sine, np.sin(x), rtol=3e-16, atol=1e-300)
    np.testing.assert_allclose(cosine, np.cos(x), rtol=3e-16, atol=0.0)
    assert np.all(np.isnan(np.asarray(_sincos(np.array([np.nan, np.inf, -np.inf]))[0])))


def test_derivatives_are_cos_and_minus_sin():
    x = np.random.default_rng(1).uniform(-20.0, 20.0, 200)
    d_sine = jax.vmap(jax.grad(lambda t: sincos(t)[0]))(x)
    d_cosine = jax.vmap(jax.grad(lambda t: sincos(t)[1]))(x)
    dd_sine = jax.vmap(jax.grad(jax.grad(lambda t: sincos(t)[0])))(x)
    np.testing.assert_allclose(d_sine, np.cos(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(d_cosine, -np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(dd_sine, -np.sin(x), rtol=0, atol=2.3e-16)
    # forward mode (the linearised propagation's Jacobians) agrees with reverse mode
    forward = jax.jacfwd(lambda t: jnp.stack(sincos(t)))(jnp.asarray(x[:5]))
    np.testing.assert_allclose(np.asarray(forward)[0], np.diag(np.cos(x[:5])), rtol=0, atol=2.3e-16)


def test_other_dtypes_use_jax_sin_and_cos():
    x = jnp.linspace(-3.0, 3.0, 7, dtype=jnp.float32)
    sine, cosine = sincos(x)
    assert sine.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(sine), np.asarray(jnp.sin(x)))
    np.testing.assert_array_equal(np.asarray(cosine), np.asarray(jnp.cos(x)))
