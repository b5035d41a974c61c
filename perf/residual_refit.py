"""What does a new fit of the ``residual`` learner's force cost in compilation? Prints JSON.

Every ``residual`` iteration refits the force ``W`` of
:mod:`simpilco.learners.correction` and then evaluates policies on the
corrected model ``f_W``: L-BFGS on ``J`` and its gradient, the CMA-ES
search, the refinement. If ``W`` were part of the compiled programs, each
fit would compile them anew. This times, for ``--fits`` successive random
fits on one system:

* ``grad_first_s``: the first call of ``(J, dJ/dtheta)`` of the corrected
  model without a GP (the refinement's objective), compilation included
  when the fit needs one;
* ``grad_steady_s``: the median of ``--repeats`` further calls (no compilation);
* ``cma_short_s`` and ``cma_long_s``: the anchored CMA-ES search of
  :func:`~simpilco.learners.anchored_search.anchored_cma` with ``--generations``
  and ten times as many generations; their difference is the search's
  steady cost, the short one's excess over a tenth of that its fixed cost
  (compilation, the goal LQR).

The first fit pays the compilation in any case; the later fits show
whether it is paid again.

Usage::

    .venv/bin/python perf/residual_refit.py
    .venv/bin/python perf/residual_refit.py --system cartpole-band/k50 --fits 4
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import numpy as np
from _output import print_results

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy, evaluate_policy
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.refinement import simplified_propagation
from simpilco.systems import get_system


def _seconds(fn) -> float:
    started = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="cartpole-band/k25")
    parser.add_argument("--fits", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--generations", type=int, default=3)
    parser.add_argument("--centres", type=int, default=50)
    args = parser.parse_args()

    system = get_system(args.system)
    angles = tuple(system.angle_indices)
    policy = RBFPolicy.for_system(system, args.centres)
    params = policy.init_params(0, system.init_mean, system.init_cov)
    n_basis = system.state_dim + len(angles) + system.control_dim + 1
    rng = np.random.default_rng(0)
    fits = []
    for _ in range(args.fits):
        weights = 0.1 * rng.standard_normal((n_basis, system.control_dim))
        model = CorrectedSystem(system, weights)
        propagation = simplified_propagation(model)

        def grad(propagation=propagation):
            return evaluate_policy(policy, params, *propagation)

        def search(generations, model=model):
            return anchored_cma(
                model, policy, seed=1, sigma=0.5, popsize=20, generations=generations, runs=1
            ).theta

        first = _seconds(grad)
        steady = statistics.median(_seconds(grad) for _ in range(args.repeats))
        short = _seconds(lambda: search(args.generations))
        long = _seconds(lambda: search(10 * args.generations))
        fits.append(
            {
                "grad_first_s": first,
                "grad_steady_s": steady,
                "cma_short_s": short,
                "cma_long_s": long,
            }
        )
    print_results(
        {
            "system": args.system,
            "generations": args.generations,
            "fits": fits,
        }
    )


if __name__ == "__main__":
    main()
