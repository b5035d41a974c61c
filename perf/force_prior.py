"""How well does the ``residual`` learner's fitted force carry over to a new rollout? Prints JSON.

For every thesis and mismatch configuration (or ``--systems``), four rollouts
of random pushes (uniform in ``±u_max``, two of them at 30 %) are drawn from
the real system. A force is fitted on one rollout
(:func:`~simpilco.learners.correction.fit_correction`) and judged on another:
the spread of the corrected model's one-step errors there over the spread of
the uncorrected model's, per state coordinate (below 1: the force helps),
the median over the four pairs. Each configuration is fitted with each
``--prior-weights`` value (``mu`` of the force's prior; ``0`` leaves the
ridge ``lambda`` alone), with the cart-position coefficient where there is a
cart.

``mountain-car`` is then fitted on one rollout of a policy that pushes at
``u`` in ``[0.986, 1]``, a little less where the hill is steep, and judged on a
rollout pushing at ``-1``: the case where the data cannot tell ``u`` from the
constant.

Usage::

    .venv/bin/python perf/force_prior.py
    .venv/bin/python perf/force_prior.py --systems cartpole-band/k25 --prior-weights 0,0.1,1
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from _output import print_results

from simpilco.experiments.suite import SUITES
from simpilco.learners.correction import corrected_step, fit_correction
from simpilco.systems import get_system


def _forced_steps(system):
    """``(W, states, controls) -> f_W`` of every transition: one program per system."""
    one = lambda w, x, u: corrected_step(system, w, x, u)  # noqa: E731
    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0)))


def _errors(steps, weights, rollout) -> np.ndarray:
    states = rollout.states
    seen = np.isfinite(states[1:]).all(1) & np.isfinite(states[:-1]).all(1)
    moving = np.any(states[1:] != states[:-1], axis=1)  # not held at a goal
    predicted = np.asarray(steps(jnp.asarray(weights), states[:-1], rollout.controls))
    return (states[1:] - predicted)[seen & moving]


def _carry_over(system, steps, fitted_on, judged_on, mu: float):
    """``(error ratio (D,), W)`` of a force fitted on ``fitted_on``, judged on ``judged_on``."""
    fit = fit_correction(system, [(fitted_on.states, fitted_on.controls)], prior_weight=mu)
    ratio = _errors(steps, fit.weights, judged_on).std(0)
    return ratio / _errors(steps, 0 * fit.weights, judged_on).std(0), fit.weights


def _random_pushes(system, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(4):
        share = 0.3 if k % 2 else 1.0
        push = lambda _x, s=share: rng.uniform(-system.u_max, system.u_max, 1) * s  # noqa: E731
        out.append(system.real_rollout(push, seed=k))
    return out


def main() -> None:
    names = [*SUITES["thesis"].systems, *SUITES["mismatch"].systems]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", default=",".join(names))
    parser.add_argument("--prior-weights", default="0,0.1")
    args = parser.parse_args()
    weights = [float(w) for w in args.prior_weights.split(",")]
    results: dict = {"random_pushes": {}, "prior_weights": weights}
    for name in args.systems.split(","):
        system = get_system(name)
        steps = _forced_steps(system)
        rollouts = _random_pushes(system, 0)
        row = {}
        for mu in weights:
            pairs = [_carry_over(system, steps, rollouts[a], rollouts[b], mu) for a, b in
                     ((0, 1), (1, 0), (2, 3), (3, 2))]  # fmt: skip
            row[f"mu={mu:g}"] = {
                "error_ratio_median": np.median([r for r, _ in pairs], 0).round(4).tolist(),
                "first_coefficient": [round(float(w[0, 0]), 3) for _, w in pairs],
            }
        results["random_pushes"][name] = row
    car = get_system("mountain-car")
    car_steps = _forced_steps(car)
    forward = car.real_rollout(lambda x: np.array([1.0 - 0.007 * (1 + np.cos(3 * x[0]))]), 0)
    backward = car.real_rollout(lambda _x: np.array([-1.0]), 1)
    results["mountain_car_one_push_direction"] = {
        f"mu={mu:g}": {
            "error_ratio": ratio.round(4).tolist(),
            "weights": weights_.ravel().round(3).tolist(),
        }
        for mu in weights
        for ratio, weights_ in [_carry_over(car, car_steps, forward, backward, mu)]
    }
    print_results(results)


if __name__ == "__main__":
    main()
