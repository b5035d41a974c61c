"""How robust is a CMA-ES swing-up, and what does the Gaussian propagation make of it? Prints JSON.

On a band cart-pole with the band's force known exactly (the corrected model
``f_W`` of :mod:`simpilco.learners.correction` with ``W`` = ``-k`` on the cart
position and nothing else), for each ``--seeds``:

1. one anchored CMA-ES run (:func:`~simpilco.learners.anchored_search.anchored_cma`,
   ``--generations``) on that model;
2. for its policy: the mean-start cost CMA-ES scored; ``J`` of ``N(mu_0, S_0)``
   by linearisation and by the unscented transform
   (:mod:`simpilco.engine.residual`, no GP); and the average cost and success
   share of ``--samples`` deterministic rollouts from initial states drawn
   from ``N(mu_0, S_0)`` (the Monte Carlo truth the two approximate);
3. the same for every stage of
   :func:`~simpilco.learners.refinement.refine_by_continuation`
   (``--stage-iterations`` L-BFGS iterations a stage).

With the same steps on the model fitted from real rollouts, an earlier measurement
found that a CMA-ES swing-up with mean-start cost 4.5 had J = 38.5 (linearised) and
36.5 (unscented) of 40 while sampled rollouts cost 17.4
(``docs/notes/residual-correction.md``, "Where the k = 50 swing-up is lost").

Usage::

    .venv/bin/python perf/swingup_robustness.py
    .venv/bin/python perf/swingup_robustness.py --generations 20 --samples 100 \\
        --stage-iterations 5 --seeds 0   # a smoke run, about a minute
"""

from __future__ import annotations

import argparse
import time

import jax.numpy as jnp
import numpy as np
from _output import print_results

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy, evaluate_policy
from simpilco.engine.residual import simplified_model
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.correction import CorrectedSystem
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs, unravel_flat
from simpilco.learners.refinement import (
    CONTINUATION_SCALES,
    refine_by_continuation,
    simplified_propagation,
)
from simpilco.learners.strategies import strategy
from simpilco.systems import get_system


def _exact_band_model(system) -> CorrectedSystem:
    """``f_W`` with the band's ``-k x_c`` as its only term (basis order: ``[s without angles,
    u, sin, cos, 1]``, :func:`~simpilco.engine.propagation.dynamics_features`)."""
    cart = system.success.cart_index
    if not hasattr(system.config, "k") or cart is None:
        raise SystemExit("a band cart-pole is needed (a config field k and a cart)")
    plain = [i for i in range(system.state_dim) if i not in system.angle_indices]
    n_basis = len(plain) + system.control_dim + 2 * len(system.angle_indices) + 1
    weights = np.zeros((n_basis, system.control_dim))
    weights[plain.index(cart), 0] = -system.config.k
    return CorrectedSystem(system, weights)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="cartpole-band/k50")
    parser.add_argument("--seeds", default="0,1", help="comma-separated CMA-ES seeds")
    parser.add_argument("--generations", type=int, default=300)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--stage-iterations", type=int, default=100)
    args = parser.parse_args()

    system = get_system(args.system)
    model_system = _exact_band_model(system)
    model = simplified_model(model_system.simplified_step)
    policy = RBFPolicy.for_system(system, strategy("residual").default_centres(system))
    rng = np.random.default_rng(0)
    starts = system.sample_initial_states(rng, args.samples)
    propagations = {m: simplified_propagation(model_system, m) for m in ("linearise", "unscented")}

    def describe(theta) -> dict:
        params = unravel_flat(policy)(jnp.asarray(theta))
        out = {}
        for method, propagation in propagations.items():
            J = evaluate_policy(policy, params, *propagation, gradient=False).J
            out[f"J_{method}"] = float(J)
        ok = rollouts_succeed(model, system, policy, theta, starts)
        out["J_sampled"] = float(sampled_costs(model, system, policy, theta, starts)[0])
        out["sampled_success"] = float(np.mean(ok))
        return out

    results = []
    for seed in (int(s) for s in args.seeds.split(",")):
        started = time.perf_counter()
        found = anchored_cma(
            model_system,
            policy,
            seed=seed,
            sigma=1.0,
            popsize=40,
            generations=args.generations,
            runs=1,
        )
        cma_seconds = time.perf_counter() - started
        started = time.perf_counter()
        stages = refine_by_continuation(
            model_system, policy, found.theta, iterations=args.stage_iterations
        )
        continuation_seconds = time.perf_counter() - started
        results.append(
            {
                "seed": seed,
                "cma_mean_start_cost": found.cost,
                "cma_seconds": cma_seconds,
                "continuation_seconds": continuation_seconds,
                "cma": describe(found.theta),
                "continuation": [
                    {"scale": scale, **describe(theta)}
                    for scale, theta in zip(CONTINUATION_SCALES, stages, strict=True)
                ],
            }
        )
    print_results(
        {
            "system": args.system,
            "generations": args.generations,
            "samples": args.samples,
            "stage_iterations": args.stage_iterations,
            "runs": results,
        }
    )


if __name__ == "__main__":
    main()
