"""The optimisers of the policy search: L-BFGS (scipy) on pytrees, CMA-ES (pycma) on vectors."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np
import scipy.optimize
from jax.flatten_util import ravel_pytree
from threadpoolctl import threadpool_limits

__all__ = ["CMARun", "OptimisationResult", "cmaes", "lbfgs"]


@dataclass(frozen=True)
class OptimisationResult:
    """Best point found and what it cost.

    Attributes:
        x: best parameters (for :func:`lbfgs` the pytree it started from, for
            :func:`cmaes` a vector).
        value: objective at ``x``.
        iterations: L-BFGS iterations or CMA-ES generations used.
        evaluations: objective evaluations.
        restarts: L-BFGS restarts after a stalled line search.
        message: the optimiser's stopping reason.
    """

    x: Any
    value: float
    iterations: int
    evaluations: int
    restarts: int
    message: str


def lbfgs(
    value_and_grad: Callable[[Any], tuple[float, Any]],
    x0: Any,
    *,
    max_iterations: int,
    restarts: int,
    seed: int,
    callback: Callable[[int, float], None] | None = None,
) -> OptimisationResult:
    """Minimise with L-BFGS(-B); restart from a perturbed best point when the line search stalls.

    ``x0`` is any pytree of arrays (a policy's parameters) and
    ``value_and_grad(x) -> (f, df/dx)`` takes and returns that pytree; the
    search runs on the flat vector of its leaves (``ravel_pytree``) and
    returns the best point as a pytree again.

    A stall (scipy's ``ABNORMAL_TERMINATION_IN_LNSRCH``, typical when the
    gradient is only accurate to round-off) restarts from the best point
    plus ``1e-2 * max(1, |x|)`` Gaussian noise, within the remaining
    iteration budget. The best point over all attempts is returned.
    Non-finite objective values are treated as ``+inf``.
    """
    rng = np.random.default_rng(seed)
    flat0, unravel = ravel_pytree(x0)
    best_x, best_f = np.array(flat0, dtype=float), np.inf
    state = {"evals": 0, "iter": 0}

    def fun(x):
        state["evals"] += 1
        f, g = value_and_grad(unravel(x))
        f = float(f)
        g = np.asarray(ravel_pytree(g)[0], dtype=float)
        if not (np.isfinite(f) and np.all(np.isfinite(g))):
            return np.inf, np.zeros_like(x)
        return f, g

    def step(intermediate_result):
        state["iter"] += 1
        if callback is not None:
            callback(state["iter"], float(intermediate_result.fun))

    x = best_x
    used_restarts, message = 0, ""
    for attempt in range(restarts + 1):
        remaining = max_iterations - state["iter"]
        if remaining <= 0:
            break
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = scipy.optimize.minimize(
                fun, x, jac=True, method="L-BFGS-B", callback=step, options={"maxiter": remaining}
            )
        message = str(res.message)
        if np.isfinite(res.fun) and res.fun < best_f:
            best_x, best_f = np.array(res.x), float(res.fun)
        if "ABNORMAL" not in message or attempt == restarts:
            break
        used_restarts += 1
        x = best_x + 1e-2 * np.maximum(1.0, np.abs(best_x)) * rng.standard_normal(best_x.shape)
    if not np.isfinite(best_f):
        best_f = float(fun(best_x)[0])
    return OptimisationResult(
        unravel(best_x), best_f, state["iter"], state["evals"], used_restarts, message
    )


def cmaes(
    batch_objective: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    *,
    sigma: float,
    popsize: int,
    max_generations: int,
    seed: int,
    callback: Callable[[int, float], None] | None = None,
) -> OptimisationResult:
    """Minimise with Hansen's CMA-ES (pycma), one batched call per generation.

    Args:
        batch_objective: ``(lambda, n) -> (lambda,)``, the whole population at once.
        x0: initial mean.
        sigma: initial step size.
        popsize: population size; 0 for pycma's default ``4 + floor(3 ln n)``.
        max_generations: budget; pycma's own stopping criteria apply too.
        seed: seeds pycma (whose own seed 0 would mean "random") and restarts.

    The search is a :class:`CMARun` advanced once by ``max_generations``.
    """
    run = CMARun(batch_objective, x0, sigma=sigma, popsize=popsize, seed=seed, callback=callback)
    return run.advance(max_generations)


class CMARun:
    """A CMA-ES search (pycma) that can be advanced, and advanced again from where it stopped.

    Args: as :func:`cmaes`, less the budget, which each :meth:`advance` gives.

    When pycma stops on a flat fitness landscape (every candidate equally
    bad, typical of a saturating cost far from the target), the search
    restarts from a new random point within the remaining generations; when
    it stops for another reason (converged), it is over and :meth:`advance`
    returns at once.

    pycma's linear algebra runs on one BLAS thread: after JAX has started
    its own thread pool, multi-threaded OpenBLAS made pycma's
    eigendecomposition of a 65 x 65 covariance about 50 times slower
    (measured: 1000 generations 31-40 s instead of 6-8 s).
    """

    def __init__(
        self,
        batch_objective: Callable[[np.ndarray], np.ndarray],
        x0: np.ndarray,
        *,
        sigma: float,
        popsize: int,
        seed: int,
        callback: Callable[[int, float], None] | None = None,
    ) -> None:
        self._objective, self._callback = batch_objective, callback
        self._x0, self._sigma, self._popsize = np.asarray(x0, dtype=float), sigma, popsize
        self._rng = np.random.default_rng(seed)
        self._start = self._x0
        self._es: cma.CMAEvolutionStrategy | None = None
        self._finished = False
        self._best_x, self._best_f = self._x0, np.inf
        self._generations = self._evaluations = self._restarts = 0
        self._stop = ""

    @property
    def finished(self) -> bool:
        """Whether pycma ended the search (converged): advancing it changes nothing."""
        return self._finished

    def advance(self, generations: int) -> OptimisationResult:
        """Run up to ``generations`` more generations; the best point of the whole search."""
        limit = self._generations + generations
        with threadpool_limits(1, user_api="blas"):
            while self._generations < limit and not self._finished:
                self._advance_strategy(limit)
        return OptimisationResult(
            self._best_x,
            self._best_f,
            self._generations,
            self._evaluations + (0 if self._es is None else int(self._es.result.evaluations)),
            self._restarts,
            self._stop,
        )

    def _advance_strategy(self, limit: int) -> None:
        """Generations of the current pycma strategy (a new one if none) up to ``limit``."""
        if self._es is None:
            options = {"seed": int(self._rng.integers(1, 2**31 - 1)), "verbose": -9}
            if self._popsize:
                options["popsize"] = self._popsize
            self._es = cma.CMAEvolutionStrategy(self._start, self._sigma, options)
        es = self._es
        while self._generations < limit and not es.stop():
            candidates = es.ask()
            values = np.asarray(self._objective(np.stack(candidates)), dtype=float)
            values = np.where(np.isfinite(values), values, 1e10)
            es.tell(candidates, values.tolist())
            self._generations += 1
            if es.result.fbest < self._best_f:
                self._best_x = np.asarray(es.result.xbest, dtype=float)
                self._best_f = float(es.result.fbest)
            if self._callback is not None:
                self._callback(self._generations, self._best_f)
        stopped = es.stop()
        if not stopped:
            self._stop = f"generation budget ({self._generations})"
            return
        self._evaluations += int(es.result.evaluations)
        self._es = None
        self._stop = ", ".join(f"{k}={v}" for k, v in stopped.items())
        if "tolflatfitness" not in stopped:
            self._finished = True
            return
        # A flat landscape (every candidate equally bad): restart elsewhere.
        self._restarts += 1
        self._start = self._x0 + self._sigma * self._rng.standard_normal(self._x0.shape)
