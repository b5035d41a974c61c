"""Benchmark of the probabilistic engine: J(theta) and dJ/dtheta.

Prints one JSON object: per case the compile time of ``evaluate_policy``
without and with the gradient (their first call, less one steady-state
run; the first call itself is reported too), the steady-state
median milliseconds of one evaluation of each, the problem sizes, the
counted work (exponentials and approximate flops per evaluation) and how
far the measured time is from what this machine does for that work
(``ns_per_exp``: time of a jitted ``exp(A).sum()`` over an ``n x n``
float64 array, per element; ``pair_floor_ms``: a minimal fused pass
``sum(W * exp(r + c^T + 2 a M b^T))`` of the covariance formula, times the
number of output pairs and steps; both timed inside a jitted ``lax.scan``
so that per-call dispatch is not counted).

Usage::

    .venv/bin/python perf/engine.py                 # all cases
    .venv/bin/python perf/engine.py --quick         # fewer repeats
    .venv/bin/python perf/engine.py --cases pendulum,cartpole
    .venv/bin/python perf/engine.py --profile       # + where the time goes
    .venv/bin/python perf/engine.py --scaling       # cart-pole J against n and H

Training data are synthetic (random states and controls, a smooth
pendulum/cart-pole-like target), hyperparameters PILCO's initial ones
(``make_data`` + ``initial_hyperparameters``, not fitted): the time does
not depend on their values.

Counting (per evaluation of J, horizon H, GP with E outputs on n points
and D_in inputs, RBF policy with N centres, F controls, P features):

* GP mean and V: ``E n H`` exponentials;
* GP covariance: ``E(E+1)/2 n^2 H`` exponentials, each with a
  ``2 D_in`` flop inner product (the ``a M b^T`` matmul) and ~5 flops
  (two adds, the weight product and the sum);
* policy: ``F(F+1)/2 N^2 H + F N H`` (its moments) and ``F N^2`` (its
  weights ``(K + sn^2 I)^-1 t``, computed once per evaluation with an
  ``N^3/3``-flop factorisation);
* the gradient: reverse mode through checkpointed pair passes evaluates
  every forward exponential twice (forward, recomputation of the pair in
  the backward pass) plus the adjoint arithmetic (two more ``n x n x D_in``
  products), so ``2x`` the exponentials and ``~3-4x`` the flops.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

import simpilco.engine  # noqa: F401  (float64)
from simpilco.engine import (
    Gaussian,
    GPDynamics,
    RBFPolicy,
    SaturatingCost,
    dynamics_features,
    evaluate_policy,
    gp_moments,
    make_data,
    posterior,
    zero_reference,
)
from simpilco.engine.gp import initial_hyperparameters
from simpilco.experiments.machine import machine_info

CASES = {
    # name: (system, outputs E = state dim, training points n, horizon H, centres N)
    "pendulum": ("pendulum", 2, 200, 40, 20),
    "cartpole": ("cartpole", 4, 400, 40, 10),
    "cartpole-50": ("cartpole", 4, 400, 40, 50),
    "cartpole-k120": ("cartpole", 4, 1200, 80, 10),
}
TARGET_MS = {"pendulum": 10.0, "cartpole": 100.0, "cartpole-50": 100.0}  # steady-state aims
COMPILE_TARGET_S = 20.0


# ----------------------------------------------------------------------------- problem


def _toy_dynamics(states, controls, system):
    dt = 0.1
    if system == "pendulum":
        dphi, phi = states.T
        acc = controls[:, 0] - 9.82 * np.sin(phi) - 0.1 * dphi
        return np.stack([dt * acc, dt * dphi + 0.5 * dt**2 * acc], axis=1)
    x, dx, dth, th = states.T
    u = controls[:, 0]
    ddx = (u - 0.5 * dx + 0.2 * dth**2 * np.sin(th)) / (1.0 + 0.3 * np.sin(th) ** 2)
    ddth = -9.82 * np.sin(th) / 0.5 - ddx * np.cos(th) / 0.5
    return dt * np.stack([dx + 0.5 * dt * ddx, ddx, ddth, dth + 0.5 * dt * ddth], axis=1)


def build(system: str, n: int, horizon: int, centres: int, seed: int = 0) -> dict:
    """GP, policy, cost, initial state and zero reference for one case."""
    rng = np.random.default_rng(seed)
    if system == "pendulum":
        D, F, angles, u_max, length, width = 2, 1, (1,), 2.5, 1.0, 0.5
        lo, hi = np.array([-6.0, -np.pi]), np.array([6.0, 2.0 * np.pi])
    else:
        D, F, angles, u_max, length, width = 4, 1, (3,), 10.0, 0.5, 0.25
        lo, hi = np.array([-1.0, -3.0, -8.0, -np.pi]), np.array([1.0, 3.0, 8.0, 2.0 * np.pi])
    states = rng.uniform(lo, hi, (n, D))
    controls = rng.uniform(-u_max, u_max, (n, F))
    targets = _toy_dynamics(states, controls, system) + 0.01 * rng.standard_normal((n, D))
    data = make_data(dynamics_features(states, controls, angles), targets)
    gp = posterior(data, initial_hyperparameters(data))
    policy = RBFPolicy(D, F, u_max=u_max, angle_indices=angles, n_centres=centres)
    spread = np.diag(((hi - lo) / 4.0) ** 2)
    params = policy.init_params(seed, (lo + hi) / 2.0, spread)
    T = np.zeros((2, D + 2))
    T[0, D], T[1, D + 1] = length, -length
    if system == "cartpole":
        T[0, 0] = 1.0
    cost = SaturatingCost(jnp.asarray(T), jnp.asarray([0.0, length]), jnp.asarray(width))
    init = Gaussian(jnp.zeros(D), jnp.asarray(0.1**2 * np.eye(D)))
    return {
        "policy": policy,
        "params": params,
        "gp": gp,
        "cost": cost,
        "init": init,
        "reference": zero_reference(horizon, D, F),
        "angles": angles,
        "D": D,
        "F": F,
        "E": D,
        "D_in": int(data.inputs.shape[1]),
        "P": policy.feature_dim,
    }


# ----------------------------------------------------------------------------- timing


def _first_call_s(fn) -> float:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def _median_ms(fn, repeats: int) -> tuple[float, list[float]]:
    jax.block_until_ready(fn())  # warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times), times


def _per_iteration_ms(body, operands, iterations: int, repeats: int) -> float:
    """Median ms per iteration of ``body(offset, *operands)`` run ``iterations`` times
    inside one jitted ``lax.scan`` (no dispatch overhead; the scalar ``offset``
    differs per iteration so nothing is hoisted out of the loop)."""
    offsets = jnp.linspace(0.0, 1e-3, iterations)

    @jax.jit
    def loop(*ops):
        def step(acc, off):
            return acc + body(off, *ops), None

        return jax.lax.scan(step, jnp.zeros(()), offsets)[0]

    ms, _ = _median_ms(lambda: loop(*operands), repeats)
    return ms / iterations


def ns_per_exp(n: int, repeats: int, iterations: int = 40) -> float:
    """ns per element of ``exp(A).sum()`` over an ``n x n`` float64 array (in a scan)."""
    a = jnp.asarray(np.random.default_rng(0).uniform(-5.0, 0.0, (n, n)))
    ms = _per_iteration_ms(lambda off, a: jnp.exp(a + off).sum(), (a,), iterations, repeats)
    return 1e6 * ms / (n * n)


def pair_floor_ms(n: int, d_in: int, repeats: int, iterations: int = 40) -> float:
    """ms of one minimal fused pair pass ``sum(W * exp(r + c^T + 2 a M b^T))`` (in a scan)."""
    rng = np.random.default_rng(1)
    ops = (
        jnp.asarray(rng.standard_normal((n, d_in))),
        jnp.asarray(rng.standard_normal((n, d_in))),
        jnp.asarray(0.01 * np.eye(d_in)),
        jnp.asarray(rng.uniform(-3, 0, n)),
        jnp.asarray(rng.uniform(-3, 0, n)),
        jnp.asarray(rng.standard_normal((n, n))),
    )

    def body(off, a, b, M, r, c, W):
        return (W * jnp.exp(r[:, None] + c[None, :] + 2.0 * (a @ (M + off)) @ b.T)).sum()

    return _per_iteration_ms(body, ops, iterations, repeats)


# ----------------------------------------------------------------------------- counting


def count_work(E: int, n: int, H: int, N: int, F: int, P: int, d_in: int, D: int) -> dict:
    pairs = E * (E + 1) // 2
    gp_cov_exps = pairs * n * n * H
    gp_mean_exps = E * n * H
    pol_pairs = F * (F + 1) // 2
    policy_exps = (pol_pairs * N * N + F * N) * H + F * N * N
    exps = gp_cov_exps + gp_mean_exps + policy_exps
    gp_cov_flops = pairs * H * (n * n * (2 * d_in + 5) + 2 * n * d_in * d_in + d_in**3)
    gp_mean_flops = E * H * (n * d_in * (2 * d_in + 4) + d_in**3)
    policy_flops = H * pol_pairs * (N * N * (2 * P + 5) + 2 * N * P * P) + F * (
        N * N * (2 * P + 3) + N**3 // 3 + 2 * N * N
    )
    step_flops = H * 40 * (D + F + 2) ** 3  # small dense algebra of the step, rough
    flops = gp_cov_flops + gp_mean_flops + policy_flops + step_flops
    return {
        "output_pairs": pairs,
        "exps_per_J": exps,
        "exps_gp_covariance": gp_cov_exps,
        "exps_gp_mean": gp_mean_exps,
        "exps_policy": policy_exps,
        "flops_per_J_approx": flops,
        "exps_per_grad_approx": 2 * exps,
        "flops_per_grad_approx": 4 * flops,
    }


# ----------------------------------------------------------------------------- cases


def run_case(name: str, repeats: int, profile: bool, machine_cache: dict) -> dict:
    system, E, n, H, N = CASES[name]
    p = build(system, n, H, N)
    model = GPDynamics(p["gp"], p["reference"], p["angles"])
    call_args = (p["policy"], p["params"], model, p["cost"], p["init"])

    def value():
        return evaluate_policy(*call_args, gradient=False).J

    def value_and_grad():
        evaluation = evaluate_policy(*call_args)
        return evaluation.J, evaluation.grad

    first_grad_s = _first_call_s(value_and_grad)
    first_J_s = _first_call_s(value)
    J_ms, J_all = _median_ms(value, repeats)
    G_ms, G_all = _median_ms(value_and_grad, repeats)
    # the first call = tracing + compilation + one run; the run is taken off
    compile_grad_s = first_grad_s - 1e-3 * min(G_all)
    compile_J_s = first_J_s - 1e-3 * min(J_all)
    j_value = float(value())
    grad_flat, _ = ravel_pytree(value_and_grad()[1])

    work = count_work(E, n, H, N, p["F"], p["P"], p["D_in"], p["D"])
    if n not in machine_cache:
        machine_cache[n] = {
            "ns_per_exp": ns_per_exp(n, repeats),
            "pair_floor_ms": pair_floor_ms(n, p["D_in"], repeats),
        }
    mc = machine_cache[n]
    exp_floor_ms = work["exps_per_J"] * mc["ns_per_exp"] * 1e-6
    pair_floor_J_ms = mc["pair_floor_ms"] * work["output_pairs"] * H
    out = {
        "system": system,
        "n": n,
        "E": E,
        "D_in": p["D_in"],
        "H": H,
        "N_centres": N,
        "policy_features": p["P"],
        "params": int(grad_flat.size),
        "compile_s": {"J_and_grad": compile_grad_s, "J": compile_J_s},
        "first_call_s": {"J_and_grad": first_grad_s, "J": first_J_s},
        "J_ms_median": J_ms,
        "J_and_grad_ms_median": G_ms,
        "J_ms_min": min(J_all),
        "J_and_grad_ms_min": min(G_all),
        "repeats": repeats,
        "J_value": j_value,
        "grad_finite": bool(np.all(np.isfinite(np.asarray(grad_flat)))),
        **work,
        "ns_per_exp_measured": mc["ns_per_exp"],
        "exp_floor_J_ms": exp_floor_ms,
        "pair_pass_floor_ms": mc["pair_floor_ms"],
        "pair_floor_J_ms": pair_floor_J_ms,
        "J_over_exp_floor": J_ms / exp_floor_ms,
        "J_over_pair_floor": J_ms / pair_floor_J_ms,
        "grad_over_J": G_ms / J_ms,
        "achieved_gflops_J": work["flops_per_J_approx"] / (J_ms * 1e6),
        "ns_per_exp_achieved_J": 1e6 * J_ms / work["exps_per_J"],
    }
    if name in TARGET_MS:
        out["target_ms"] = TARGET_MS[name]
        out["meets_target_J"] = J_ms <= TARGET_MS[name]
        out["meets_target_J_and_grad"] = G_ms <= TARGET_MS[name]
    out["meets_compile_target"] = compile_grad_s <= COMPILE_TARGET_S
    if profile:
        out["profile"] = profile_case(p, H, repeats, J_ms, G_ms)
    return out


def profile_case(p: dict, H: int, repeats: int, J_ms: float, G_ms: float) -> dict:
    """Where the time goes.

    ``gp_moments`` and ``policy.moments`` are timed at a representative
    input, each H times inside one jitted scan (so without per-call
    dispatch), forward and forward + VJP; their shares of J and of
    (J, dJ) follow. The rest is the step's small algebra, the expected
    cost and the scan itself.
    """
    gp, policy, params = p["gp"], p["policy"], p["params"]
    x = np.asarray(gp.inputs)
    m = jnp.asarray(x.mean(0))
    S = jnp.asarray(0.05 * np.diag(x.var(0)))
    D = p["D"]
    pm = jnp.zeros(D)
    pS = jnp.asarray(0.1**2 * np.eye(D))

    def gp_fwd(off, gp, m, S):
        mm = gp_moments(gp, m + off, S)
        return mm.mean.sum() + mm.cov.sum() + mm.input_output.sum()

    def gp_grad(off, gp, m, S):
        g = jax.grad(lambda m, S: gp_fwd(off, gp, m, S), argnums=(0, 1))(m, S)
        return g[0].sum() + g[1].sum()

    def pol_fwd(off, params, m, S):
        mm = policy.moments(params, m + off, S)
        return mm.mean.sum() + mm.cov.sum() + mm.input_output.sum()

    def pol_grad(off, params, m, S):
        g = jax.grad(lambda th, m, S: pol_fwd(off, th, m, S), argnums=(0, 1, 2))(params, m, S)
        return sum(leaf.sum() for leaf in jax.tree_util.tree_leaves(g))

    gp_ms = _per_iteration_ms(gp_fwd, (gp, m, S), H, repeats)
    gp_g_ms = _per_iteration_ms(gp_grad, (gp, m, S), H, repeats)
    pol_ms = _per_iteration_ms(pol_fwd, (params, pm, pS), H, repeats)
    pol_g_ms = _per_iteration_ms(pol_grad, (params, pm, pS), H, repeats)
    return {
        "forward_J_ms": J_ms,
        "J_and_grad_ms": G_ms,
        "gradient_extra_ms": G_ms - J_ms,
        "gp_moments_ms_per_call": gp_ms,
        "gp_moments_times_H_ms": gp_ms * H,
        "gp_share_of_J": gp_ms * H / J_ms,
        "gp_moments_value_and_grad_ms_per_call": gp_g_ms,
        "gp_value_and_grad_times_H_ms": gp_g_ms * H,
        "gp_share_of_J_and_grad": gp_g_ms * H / G_ms,
        "policy_moments_ms_per_call": pol_ms,
        "policy_share_of_J": pol_ms * H / J_ms,
        "policy_value_and_grad_ms_per_call": pol_g_ms,
        "policy_share_of_J_and_grad": pol_g_ms * H / G_ms,
        "rest_share_of_J": 1.0 - (gp_ms + pol_ms) * H / J_ms,
        "rest_share_of_J_and_grad": 1.0 - (gp_g_ms + pol_g_ms) * H / G_ms,
    }


SCALING_N = (100, 200, 400, 800)  # at H = 40
SCALING_H = (20, 40, 80)  # at n = 400


def _slope(xs, ys) -> float:
    """Least-squares slope of log(ys) against log(xs): the measured exponent."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def scaling(repeats: int) -> dict:
    """Median ms of J for the cart-pole case (4 outputs, 10 centres) over the number
    of training points at H = 40 and over the horizon at n = 400, with the fitted
    exponents (the aim: at most 2 in n, at most 1 in H)."""

    def j_ms(n: int, H: int) -> float:
        p = build("cartpole", n, H, 10)
        model = GPDynamics(p["gp"], p["reference"], p["angles"])
        args = (p["policy"], p["params"], model, p["cost"], p["init"])
        return _median_ms(lambda: evaluate_policy(*args, gradient=False).J, repeats)[0]

    by_n = {n: j_ms(n, 40) for n in SCALING_N}
    by_H = {H: j_ms(400, H) for H in SCALING_H}
    return {
        "J_ms_by_n_at_H40": by_n,
        "J_ms_by_H_at_n400": by_H,
        "exponent_n": _slope(list(by_n), list(by_n.values())),
        "exponent_n_upper_half": _slope(SCALING_N[-2:], [by_n[n] for n in SCALING_N[-2:]]),
        "exponent_H": _slope(list(by_H), list(by_H.values())),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 repeats instead of 10")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats per figure")
    parser.add_argument(
        "--cases", default=",".join(CASES), help=f"comma-separated subset of {','.join(CASES)}"
    )
    parser.add_argument("--profile", action="store_true", help="add the time breakdown")
    parser.add_argument(
        "--scaling", action="store_true", help="only the growth of J's time with n and H"
    )
    args = parser.parse_args(argv)
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {unknown}; choose from {list(CASES)}")
    repeats = args.repeats or (3 if args.quick else 10)
    machine_cache: dict = {}
    results = {}
    load_before = os.getloadavg()
    for name in [] if args.scaling else names:
        print(f"[engine benchmark] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        results[name] = run_case(name, repeats, args.profile, machine_cache)
        results[name]["case_wall_s"] = time.perf_counter() - t0
        results[name]["load_average_1min_after"] = os.getloadavg()[0]
    extra = {}
    if args.scaling:
        print("[engine benchmark] scaling ...", file=sys.stderr, flush=True)
        extra["scaling"] = scaling(repeats)
    report = {
        "benchmark": "simpilco.engine evaluate_policy: J and J + dJ/dtheta",
        "command": "python perf/engine.py " + " ".join(argv or sys.argv[1:]),
        "machine": {
            **machine_info(),
            "x64": bool(jax.config.jax_enable_x64),
            # other processes on the machine distort the timings; see the load
            "load_average_before": list(load_before),
            "load_average_after": list(os.getloadavg()),
        },
        "cases": results,
        **extra,
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
