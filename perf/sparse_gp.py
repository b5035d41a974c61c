"""Benchmark of the FITC sparse GP against the exact GP in policy optimisation.

For training sets of growing size from real rollouts of a system, prints one
JSON object with, per size ``n``:

* ``fit_gp_s``: exact hyperparameter training (``fit_gp``, no restarts);
* for the exact posterior and the FITC posterior on ``M`` inducing inputs
  selected as the learners select them (``select_inducing_inputs``):
  ``compile_s`` (first call of the jitted ``J`` and ``dJ/dtheta`` less one
  steady call) and ``steady_ms`` (median of the repeats);
* ``J_exact``, ``J_sparse``: the expected return of one policy under each,
  and ``policy_cost_ratio``, steady time exact / sparse;
* ``J_fitted`` with ``inducing_fit_s`` and ``inducing_iterations``: the
  same with the inducing inputs fitted to the FITC likelihood from a random
  subset, as PILCO's ``train.m`` does (``fit_inducing_inputs``).

The data are rollouts of the real system (simulated, with its measurement
noise) under random policies: RBF policies with large random targets, so
that the pendulum swings, and uniformly random controls, alternately. The
policy evaluated is the one of the first rollout; it never brings the pole
up, so its ``J`` is near the maximum and says little about accuracy. With
``--run DIR`` (a ``pilco`` run directory) the data are that run's rollouts
and the policy its last one, which is where accuracy matters. Timings are of
this machine; compare the ratios measured in one run.

Usage::

    .venv/bin/python perf/sparse_gp.py                       # cartpole, n = 300..1200
    .venv/bin/python perf/sparse_gp.py --system cartpole-band/k120 --sizes 400,800,1600
    .venv/bin/python perf/sparse_gp.py --inducing 200 --repeats 5
    .venv/bin/python perf/sparse_gp.py --run runs/cp --inducing 200
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    GPDynamics,
    RBFParams,
    RBFPolicy,
    SaturatingCost,
    evaluate_policy,
    fit_gp,
    fit_inducing_inputs,
    fitc_posterior,
    initial_inducing_inputs,
    make_data,
    select_inducing_inputs,
)
from simpilco.experiments.machine import machine_info
from simpilco.learners.config import LearnerConfig
from simpilco.learners.frame import ModelFrame
from simpilco.learners.loop import run_centres
from simpilco.runs import RunDirectory
from simpilco.systems import System, get_system


def swinging_policy(system: System, policy: RBFPolicy, seed: int):
    """PILCO's random RBF initialisation with targets 50 times larger (it swings)."""
    params = policy.init_params(seed, system.init_mean, system.init_cov)
    return params._replace(targets=params.targets * 50.0)


def rollouts(system: System, policy: RBFPolicy, count: int, seed: int):
    """``count`` real rollouts under swinging RBF policies and random controls, alternately."""
    act = jax.jit(policy.__call__)
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        if i % 2 == 0:
            params = swinging_policy(system, policy, seed + i)

            def control(state, params=params):
                return np.asarray(act(params, jnp.asarray(state)))
        else:

            def control(_state, rng=rng):
                return rng.uniform(-system.u_max, system.u_max, system.control_dim)

        r = system.real_rollout(control, seed=int(rng.integers(2**31)))
        out.append((r.states, r.controls))
    return out


def _timed(fn, repeats: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    steady = statistics.median(times)
    return max(first - steady, 0.0), 1e3 * steady


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--system", default="cartpole")
    parser.add_argument("--sizes", default="300,600,900,1200", help="training-set sizes")
    parser.add_argument("--inducing", type=int, default=300, help="inducing inputs M")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--gp-iterations", type=int, default=200)
    parser.add_argument("--run", default=None, help="a pilco run directory: its data and policy")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    if args.run is None:
        system, n_centres = get_system(args.system), 100
    else:
        run = RunDirectory.open(args.run, LearnerConfig.from_dict)
        if run.config.learner != "pilco":
            parser.error(f"--run takes a pilco run; {args.run} is {run.config.learner}")
        system = get_system(run.config.system, **run.config.system_overrides)
        n_centres = run_centres(run, system)
    angles = tuple(system.angle_indices)
    policy = RBFPolicy.for_system(system, n_centres)
    frame = ModelFrame.real_state(
        system.horizon, system.init_mean, system.init_cov, system.control_dim
    )
    cost = SaturatingCost.from_spec(system.cost)
    if args.run is None:
        data_all = rollouts(system, policy, -(-max(sizes) // system.horizon), seed=0)
        params = swinging_policy(system, policy, seed=0)  # the policy of the first rollout
    else:
        data_all = [(r.states, r.controls) for r in run.load_rollouts() if not r.failed]
        last = sorted(run.path.glob("policies/policy_*.npz"))[-1]
        with np.load(last) as stored:
            params = RBFParams(*(jnp.asarray(stored[f]) for f in RBFParams._fields))
        sizes = [len(data_all) * system.horizon]
    inputs_all, targets_all = frame.training_data(data_all, angles)

    def objective(post):
        model = GPDynamics(post, frame.reference, angles)
        return lambda: evaluate_policy(policy, params, model, cost, frame.init)

    results = []
    for n in sizes:
        inputs, targets = inputs_all[:n], targets_all[:n]
        t0 = time.perf_counter()
        gp = fit_gp(inputs, targets, restarts=0, max_iter=args.gp_iterations)
        fit_s = time.perf_counter() - t0
        row = {"n": n, "fit_gp_s": round(fit_s, 2)}
        compile_s, steady_ms = _timed(objective(gp.posterior), args.repeats)
        J_exact = float(objective(gp.posterior)()[0])
        row["exact"] = {"compile_s": round(compile_s, 2), "steady_ms": round(steady_ms, 1)}
        row["J_exact"] = J_exact
        if args.inducing < n:
            data = make_data(inputs, targets)
            selected = select_inducing_inputs(inputs, args.inducing, gp.hyperparameters)
            sparse = fitc_posterior(data, gp.hyperparameters, selected)
            compile_s, sparse_ms = _timed(objective(sparse), args.repeats)
            row["sparse"] = {"compile_s": round(compile_s, 2), "steady_ms": round(sparse_ms, 1)}
            row["J_sparse"] = float(objective(sparse)()[0])
            row["policy_cost_ratio"] = round(steady_ms / sparse_ms, 2)
            start = initial_inducing_inputs(inputs, args.inducing, seed=0)
            t0 = time.perf_counter()
            fitted = fit_inducing_inputs(data, gp.hyperparameters, start, args.gp_iterations)
            row["inducing_fit_s"] = round(time.perf_counter() - t0, 2)
            row["inducing_iterations"] = fitted.iterations
            row["J_fitted"] = float(objective(fitted.posterior)()[0])
        results.append(row)
        print(json.dumps(row), flush=True, file=sys.stderr)

    print(
        json.dumps(
            {
                "benchmark": "sparse_gp",
                "system": system.name,
                "run": args.run,
                "horizon": system.horizon,
                "inducing": args.inducing,
                "machine": machine_info(),
                "results": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
