"""Central finite differences against an exact gradient (float64), shared by the engine tests."""

import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree


def assert_matches_central_differences(value, params, grad, n_checks: int, seed: int) -> None:
    """``grad`` (a pytree like ``params``) against ``(value(p + h e_i) - value(p - h e_i)) / 2h``.

    ``n_checks`` coordinates chosen by ``seed``; ``h = 1e-5 max(1, |p_i|)``.
    The truncation error of the central difference is ``O(h^2)`` and its
    rounding error ``O(eps J / h)``, about 1e-10 here, so a relative tolerance
    of 1e-5 with an absolute floor of 1e-8 (1 + max |grad|) separates a right
    gradient from a wrong one by orders of magnitude.
    """
    flat, unravel = ravel_pytree(params)
    g = np.asarray(ravel_pytree(grad)[0])
    flat = np.asarray(flat)
    assert g.shape == flat.shape and np.all(np.isfinite(g))
    assert np.max(np.abs(g)) > 1e-3, "gradient is trivially zero; the check would be vacuous"
    idx = np.random.default_rng(seed).choice(
        flat.size, size=min(n_checks, flat.size), replace=False
    )
    floor = 1e-8 * (1.0 + np.max(np.abs(g)))
    for i in idx:
        h = 1e-5 * max(1.0, abs(flat[i]))
        e = np.zeros_like(flat)
        e[i] = h
        jp = float(value(unravel(jnp.asarray(flat + e))))
        jm = float(value(unravel(jnp.asarray(flat - e))))
        fd = (jp - jm) / (2.0 * h)
        assert abs(fd - g[i]) <= 1e-5 * abs(g[i]) + floor, (i, fd, g[i])
