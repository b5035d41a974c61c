"""Per-action latency of an exported policy in plain NumPy; prints JSON.

For the thesis' policies (RBF, 20 centres on the pendulum, 10 on the
cart-pole; ``simpilco export`` format) it times the NumPy evaluator
(:mod:`simpilco.deploy.numpy_policy`, loaded by path as on a robot) one
state at a time, as a control loop calls it: ``--repeats`` blocks of
``--calls`` calls, each block's mean per call; reported are the median and
the worst block, and the median and 99th percentile of single calls (a
block's mean includes the stalls of a loaded machine). The jitted JAX
policy is timed the same way for comparison. Target: under 100 µs per
action in NumPy. ``--policy FILE.npz`` times an exported policy instead.

Example::

    python perf/policy_latency.py --repeats 20 --calls 2000
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import RBFPolicy
from simpilco.export import EVALUATOR, export_policy

CASES = {
    "pendulum (D=2, 20 centres)": dict(state_dim=2, angle_indices=(1,), n_centres=20, u_max=2.5),
    "cart-pole (D=4, 10 centres)": dict(state_dim=4, angle_indices=(3,), n_centres=10, u_max=10.0),
}


def _evaluator():
    spec = importlib.util.spec_from_file_location("numpy_policy", EVALUATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _time(fn, states, repeats: int, calls: int) -> dict:
    for x in states[:50]:
        fn(x)  # warm-up (and compilation for JAX)
    blocks, singles = [], []
    for r in range(repeats):
        block = states[(r * calls) % len(states) :][:calls]
        started = time.perf_counter_ns()
        for x in block:
            t0 = time.perf_counter_ns()
            fn(x)
            singles.append(time.perf_counter_ns() - t0)
        blocks.append((time.perf_counter_ns() - started) / len(block) / 1e3)
    return {
        "median_us": statistics.median(blocks),
        "median_single_us": statistics.median(singles) / 1e3,
        "worst_block_us": max(blocks),
        "p99_single_us": float(np.percentile(singles, 99)) / 1e3,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--policy", type=Path, default=None, help="an exported policy .npz")
    args = parser.parse_args()
    numpy_policy = _evaluator()
    rng = np.random.default_rng(0)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        cases = CASES if args.policy is None else {str(args.policy): None}
        for name, case in cases.items():
            if case is None:
                path = args.policy
                jax_act = None
            else:
                D = case["state_dim"]
                policy = RBFPolicy(control_dim=1, **case)
                params = policy.init_params(0, np.zeros(D), np.eye(D))
                path = export_policy(policy, params, Path(tmp) / "policy.npz")
                jitted = jax.jit(policy.__call__)

                def jax_act(x, jitted=jitted, params=params):
                    return np.asarray(jitted(params, jnp.asarray(x)))

            evaluator = numpy_policy.load(path)
            states = list(rng.standard_normal((4000, evaluator.state_dim)))
            entry = {"numpy": _time(evaluator, states, args.repeats, args.calls)}
            if jax_act is not None:
                entry["jax_jit"] = _time(jax_act, states, max(3, args.repeats // 4), args.calls)
            entry["under_100us"] = entry["numpy"]["median_us"] < 100.0
            results[name] = entry
    print(
        json.dumps(
            {
                "benchmark": "policy_latency",
                "repeats": args.repeats,
                "calls_per_repeat": args.calls,
                "results": results,
                "machine": {
                    "python": platform.python_version(),
                    "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(),
                    "load_average_1min": os.getloadavg()[0],
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
