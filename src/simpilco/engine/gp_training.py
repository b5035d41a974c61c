"""GP hyperparameters by penalised evidence maximisation, as PILCO's ``train.m``.

Each output's negative log marginal likelihood on the (possibly padded,
:mod:`simpilco.engine.kernel`) data, ``K~ = L L^T``,

.. math::  -\\log p(y \\mid X, \\theta) = \\tfrac12 y^T \\tilde K^{-1} y
           + \\textstyle\\sum_i \\log L_{ii} + \\tfrac n2 \\log 2\\pi,

``n`` the number of real points, is minimised with the penalty of PILCO's
``hypCurb.m``

.. math::  \\sum_a \\Big(\\frac{\\log\\alpha_a - \\log\\sigma_a}{\\log 1000}\\Big)^{30}
         + \\sum_{a,d} \\Big(\\frac{\\log\\ell_{a,d} - \\log \\mathrm{std}(X_d)}
                            {\\log 100}\\Big)^{30},

which is flat inside a signal-to-noise ratio of 1000 and lengthscales
within a factor 100 of the data spread, and a wall outside.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
from jax.flatten_util import ravel_pytree

from simpilco.engine.kernel import GPData, GPHyperparameters, noise_variance, regularised_kernel

__all__ = [
    "initial_hyperparameters",
    "log_marginal_likelihood",
    "training_objective",
    "optimise_hyperparameters",
]

_SNR_BOUND = 1000.0
_LENGTHSCALE_RATIO_BOUND = 100.0
_PENALTY_POWER = 30
_SPREAD_FLOOR = 1e-6


def _masked_spread(values: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    n = jnp.maximum(mask.sum(), 1.0)
    mean = (values * mask[:, None]).sum(0) / n
    var = (((values - mean) ** 2) * mask[:, None]).sum(0) / jnp.maximum(n - 1.0, 1.0)
    return jnp.sqrt(var)


def initial_hyperparameters(data: GPData) -> GPHyperparameters:
    """PILCO's start: ``l = std(X)``, ``alpha = std(y)``, ``sigma = std(y) / 10``."""
    x_std = jnp.maximum(_masked_spread(data.inputs, data.mask), _SPREAD_FLOOR)
    y_std = jnp.maximum(_masked_spread(data.targets, data.mask), 1e-3)
    E = data.targets.shape[1]
    return GPHyperparameters(
        jnp.tile(jnp.log(x_std), (E, 1)), jnp.log(y_std), jnp.log(y_std / 10.0)
    )


def _nll_one(data: GPData, y, log_l, log_sf, noise_var):
    K = regularised_kernel(data, log_l, log_sf, noise_var)
    L = jnp.linalg.cholesky(K)
    y = y * data.mask
    alpha = jax.scipy.linalg.cho_solve((L, True), y)
    n = data.mask.sum()
    return 0.5 * y @ alpha + jnp.log(jnp.diag(L)).sum() + 0.5 * n * jnp.log(2.0 * jnp.pi)


@jax.jit
def log_marginal_likelihood(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    """``(E,)`` log marginal likelihood ``log p(y_a | X, theta_a)`` of each output."""
    nll = jax.vmap(_nll_one, in_axes=(None, 1, 0, 0, 0))(
        data, data.targets, hyper.log_lengthscales, hyper.log_signal_std, noise_variance(hyper)
    )
    return -nll


def _penalty(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    x_std = jnp.maximum(_masked_spread(data.inputs, data.mask), _SPREAD_FLOOR)
    log_noise = 0.5 * jnp.log(noise_variance(hyper))
    snr = ((hyper.log_signal_std - log_noise) / jnp.log(_SNR_BOUND)) ** _PENALTY_POWER
    ls = (
        (hyper.log_lengthscales - jnp.log(x_std)[None, :]) / jnp.log(_LENGTHSCALE_RATIO_BOUND)
    ) ** _PENALTY_POWER
    return snr + ls.sum(1)


@jax.jit
def training_objective(data: GPData, hyper: GPHyperparameters) -> jnp.ndarray:
    """``(E,)`` penalised negative log marginal likelihood, the quantity minimised."""
    return -log_marginal_likelihood(data, hyper) + _penalty(data, hyper)


@jax.jit
def _objective_and_grad(flat, data, unravel_template):
    def total(f):
        hyper = unravel_template(f)
        return training_objective(data, hyper).sum()

    value, grad = jax.value_and_grad(total)(flat)
    return value, grad


def optimise_hyperparameters(
    data: GPData, starts: list[GPHyperparameters], max_iter: int = 300
) -> tuple[GPHyperparameters, np.ndarray, np.ndarray]:
    """Minimise :func:`training_objective` from each start and keep the best per output.

    The outputs are independent, so their objectives are summed and
    optimised together by L-BFGS; afterwards each output takes the
    hyperparameters of the restart that reached its lowest objective.
    A start whose objective is not finite is skipped.

    Returns:
        ``(best, objectives, chosen)``: the best hyperparameters, the
        ``(R, E)`` objectives reached by every start and the ``(E,)``
        index of the start kept for each output.
    """
    finals, objectives = [], []
    for start in starts:
        flat0, unravel = ravel_pytree(start)

        def fun(f, unravel=unravel):
            value, grad = _objective_and_grad(jnp.asarray(f), data, _Unravel(unravel))
            value = float(value)
            if not np.isfinite(value):
                return 1e300, np.zeros_like(f)
            return value, np.asarray(grad, dtype=np.float64)

        x0 = np.asarray(flat0, dtype=np.float64)
        if not np.isfinite(fun(x0)[0]) or fun(x0)[0] >= 1e300:
            objectives.append(np.full(data.targets.shape[1], np.inf))
            finals.append(start)
            continue
        res = scipy.optimize.minimize(
            fun, x0, jac=True, method="L-BFGS-B", options={"maxiter": max_iter}
        )
        hyper = unravel(jnp.asarray(res.x))
        finals.append(hyper)
        obj = np.asarray(training_objective(data, hyper))
        objectives.append(np.where(np.isfinite(obj), obj, np.inf))
    objectives = np.stack(objectives)
    chosen = np.argmin(objectives, axis=0)
    stacked = jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *finals)
    E = data.targets.shape[1]
    best = jax.tree_util.tree_map(lambda leaf: leaf[chosen, jnp.arange(E)], stacked)
    return best, objectives, chosen


class _Unravel:
    """Hashable wrapper so the unravel function can be a static jit argument."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, flat):
        return self.fn(flat)

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, _Unravel)


jax.tree_util.register_static(_Unravel)
