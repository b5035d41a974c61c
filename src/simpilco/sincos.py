"""``sin x`` and ``cos x`` together, in float64, as plain vectorisable JAX arithmetic.

XLA's CPU backend evaluates a float64 ``sin`` or ``cos`` one element at a
time through the C library: about 9 and 12 ns an element on the 2-core
development machine, where an add or a multiply costs 0.2 ns. In a
population's deterministic rollouts (640 cart-poles, 40 steps of 10 RK4
sub-steps, four stages each) the pole angle's sine and cosine took more than
half of the scoring. :func:`sincos` computes both from one argument reduction
with the classical method of fdlibm (Sun's freely distributable libm, also
musl's): with ``n = round(2x / pi)`` and ``pi / 2`` split into three 33-bit
parts ``P_1 + P_2 + P_3`` and a tail ``P_t``,

.. math::

    x = n \\tfrac{\\pi}{2} + r, \\qquad r = y_0 + y_1, \\quad |r| \\le \\tfrac{\\pi}{4},

each ``n P_k`` exact for ``|n| < 2^{20}`` and the three subtractions
compensated (Cody and Waite), so ``y_0 + y_1`` carries ``r`` to about 151 bits.
On ``[-pi/4, pi/4]`` fdlibm's minimax polynomials (degree 13 for the sine, 14
for the cosine, with the tail ``y_1`` added to first order) give ``sin r`` and
``cos r``, and the quadrant ``n mod 4`` picks and signs them:

.. math::

    (\\sin x, \\cos x) = (\\sin r, \\cos r),\\ (\\cos r, -\\sin r),\\
    (-\\sin r, -\\cos r),\\ (-\\cos r, \\sin r) \\quad \\text{for } n \\equiv 0, 1, 2, 3.

Measured against NumPy's ``sin`` and ``cos`` (the C library): at most 1 ulp
apart for ``|x| < 2^20 pi / 2 = 1.6e6`` (3 % of arguments differ in the last
bit); beyond it ``n P_k`` rounds and the error is absolute: at most ``1.2e-16``
up to ``10^9``, ``4e-15`` at ``10^12`` (angles no physical rollout reaches).
The derivative is defined as ``(cos x, -sin x) dx`` from the same function (a
:func:`jax.custom_jvp`), so gradients and Jacobians of a model that uses it
are those of the exact functions to the same accuracy. Arguments that are not
float64 go to ``jnp.sin`` and ``jnp.cos``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

import simpilco._x64  # noqa: F401  (float64 before any array)

__all__ = ["sincos"]

_TWO_OVER_PI = 6.36619772367581382433e-01
_PI_OVER_2_PARTS = (
    1.57079632673412561417e00,
    6.07710050630396597660e-11,
    2.02226624871116645580e-21,
)
"""``pi / 2`` in three parts of 33 significant bits each (fdlibm's ``pio2_1, pio2_2, pio2_3``)."""
_PI_OVER_2_TAIL = 8.47842766036889956997e-32
"""``pi / 2 - sum(_PI_OVER_2_PARTS)`` (fdlibm's ``pio2_3t``)."""
_SIN = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
"""fdlibm's ``S1..S6``: ``sin r ~ r + S1 r^3 + ... + S6 r^13`` on ``[-pi/4, pi/4]``."""
_COS = (
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)
"""fdlibm's ``C1..C6``: ``cos r ~ 1 - r^2/2 + C1 r^4 + ... + C6 r^14`` on ``[-pi/4, pi/4]``."""


def _reduce(x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(n, y_0, y_1)`` with ``x = n pi/2 + y_0 + y_1`` (module docstring)."""
    n = jnp.round(x * _TWO_OVER_PI)
    first, second, third = _PI_OVER_2_PARTS
    r = x - n * first
    w = n * second
    for part in (third, _PI_OVER_2_TAIL):
        t = r
        r = t - w
        w = n * part - ((t - r) - w)
    y0 = r - w
    return n, y0, (r - y0) - w


def _sin_kernel(x: jax.Array, y: jax.Array) -> jax.Array:
    """``sin(x + y)`` for ``|x| <= pi/4`` and ``|y|`` below half an ulp of ``x``."""
    s1, s2, s3, s4, s5, s6 = _SIN
    z = x * x
    w = z * z
    r = s2 + z * (s3 + z * s4) + z * w * (s5 + z * s6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * s1)


def _cos_kernel(x: jax.Array, y: jax.Array) -> jax.Array:
    """``cos(x + y)`` for ``|x| <= pi/4`` and ``|y|`` below half an ulp of ``x``."""
    c1, c2, c3, c4, c5, c6 = _COS
    z = x * x
    w = z * z
    r = z * (c1 + z * (c2 + z * c3)) + w * w * (c4 + z * (c5 + z * c6))
    half = 0.5 * z
    one_minus = 1.0 - half
    return one_minus + (((1.0 - one_minus) - half) + (z * r - x * y))


@jax.custom_jvp
def _sincos64(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    n, y0, y1 = _reduce(x)
    s, c = _sin_kernel(y0, y1), _cos_kernel(y0, y1)
    quadrant = jnp.mod(n, 4.0)
    odd = (quadrant == 1.0) | (quadrant == 3.0)
    sine, cosine = jnp.where(odd, c, s), jnp.where(odd, s, c)
    sine = jnp.where(quadrant >= 2.0, -sine, sine)
    cosine = jnp.where((quadrant == 1.0) | (quadrant == 2.0), -cosine, cosine)
    return sine, cosine


@_sincos64.defjvp
def _sincos64_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    sine, cosine = _sincos64(x)
    return (sine, cosine), (cosine * dx, -sine * dx)


def sincos(x) -> tuple[jax.Array, jax.Array]:
    """``(sin x, cos x)`` of an array ``x`` (module docstring for the method and its accuracy)."""
    x = jnp.asarray(x)
    if x.dtype != jnp.float64:
        return jnp.sin(x), jnp.cos(x)
    return _sincos64(x)
