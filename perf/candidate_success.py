"""How often each candidate of ``residual``'s sampled choice works on the real system. Prints JSON.

For each ``--rollouts`` index ``i`` of a ``residual`` run, this takes the
candidates the iteration chose among (``candidate_params`` of its policy
file; for a run made before they were saved, the iteration's policy search
is replayed, as ``perf/replan_profile.py`` does) and the model it chose with
(rebuilt from the run's files), and gives each candidate:

* ``sampled``: the learner's score, the mean cost of rollouts of the corrected
  model plus the GP's mean from the iteration's own starts;
* ``uncertain``: the mean cost of particles of the same model with the GP's
  uncertainty drawn at every step, from the same starts,

  .. math::  x_{t+1} = f_W(x_t, u_t) + m_g(\\phi_t)
             + \\sqrt{\\sigma_g^2(\\phi_t) + \\sigma_n^2}\\,\\varepsilon_t, \\quad
             u_t = \\pi_\\theta(x_t),

  ``sigma_g^2`` the GP's latent variance, ``sigma_n^2`` its noise variance,
  ``epsilon_t ~ N(0, I)``, the same draws for every candidate;
* ``model_success``: the share of the ``sampled`` rollouts (the corrected model
  plus the GP's mean, from the same starts) that pass the success test;
* ``real_success``: the share of ``--real-rollouts`` rollouts on the real
  system (seeds ``100000 + k``, none of them the run's own) that pass the
  success test, and ``real_cost``, their mean realised cost.

``rules`` gives the candidate each way of choosing picks and its real
success: ``sampled`` (the learner's), ``uncertain`` and ``best`` (the
highest real success, what a perfect choice would get). With ``--previous``
the policy that ran before the iteration (unchanged) is one more candidate,
``previous``, which ``sampled_with_previous`` may pick; ``sampled`` and
``uncertain`` still choose among the iteration's own candidates.

Usage::

    .venv/bin/python perf/candidate_success.py RUN_DIR --rollouts 1 --real-rollouts 20
    .venv/bin/python perf/candidate_success.py RUN_DIR --rollouts 2,3 --previous
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from _output import print_results
from _replay import Iteration, iterations, replay_arguments, residual_run
from jax.flatten_util import ravel_pytree

from simpilco.engine import cost, dynamics_features
from simpilco.engine.gp import predict
from simpilco.engine.residual import simplified_model
from simpilco.learners.initial_policy import rollouts_succeed, sampled_costs, unravel_flat
from simpilco.learners.model_fit import observation_noise
from simpilco.learners.progress import Reporter
from simpilco.learners.replan import SAMPLED_STARTS
from simpilco.learners.residual import with_gp_mean
from simpilco.learners.strategies.residual import Residual


def particle_costs(model, gp, noise, policy, params, starts, seed, saturating, horizon, angles):
    """``(S,)`` summed cost of one particle from each of ``starts`` (module docstring), the
    draws of particle ``s`` from stream ``s`` of ``PRNGKey(seed)``; traceable."""
    prepared = policy.prepare(params)
    keys = jax.random.split(jax.random.PRNGKey(seed), starts.shape[0])  # one stream a particle

    def particle(x0, key):
        def step(x, k):
            u = policy.control_prepared(prepared, x)
            phi = dynamics_features(x[None], jnp.reshape(u, (1, -1)), angles)
            mean, var = predict(gp, phi)
            spread = jnp.sqrt(var[0] + noise) * jax.random.normal(k, x.shape)
            nxt = model(x, u) + mean[0] + spread
            return nxt, nxt

        states = jax.lax.scan(step, x0, jax.random.split(key, horizon))[1]
        return cost(saturating, states, angles).sum()

    return jax.vmap(particle)(starts, keys)


@partial(jax.jit, static_argnames=("policy", "horizon", "angles"))
def _uncertain(model, gp, noise, policy, flats, starts, saturating, horizon, angles):
    """``(P,)`` mean particle cost of each flat policy (module docstring)."""

    def score(flat):
        params = unravel_flat(policy)(flat)
        return particle_costs(
            model, gp, noise, policy, params, starts, 7, saturating, horizon, angles
        ).mean()

    return jax.vmap(score)(flats)


def _candidates(ctx, it: Iteration) -> tuple[list[str], np.ndarray]:
    """The names and flat parameters of iteration ``it``'s candidates: from its policy file,
    else from its policy search replayed."""
    stored = ctx.run.load_arrays(f"policies/policy_{it.index:03d}.npz")
    if stored is not None and "candidate_params" in stored:
        line = ctx.run.load_metrics()[it.index]
        return list(line["replan"]["sampled_costs"]), np.asarray(stored["candidate_params"])
    improvement = Residual().improve(ctx, it.learned, it.gp, it.start, it.index)
    names = list(improvement.metrics["replan"]["sampled_costs"])
    return names, np.asarray(improvement.arrays["candidate_params"])


def real_success(
    system, policy, act, flat, rollouts: int, *, first_seed: int = 100_000
) -> tuple[float, float]:
    """Share of real rollouts of the flat parameters ``flat`` of ``policy`` that succeed, as the
    learning loop judges a rollout, and their mean realised cost; ``act`` is the jitted
    policy, rollout ``k`` is seeded ``first_seed + k``."""
    params = unravel_flat(policy)(jnp.asarray(flat))
    successes, costs = 0, []
    for k in range(rollouts):
        done = system.real_rollout(
            lambda s: np.asarray(act(params, jnp.asarray(s, dtype=float))), seed=first_seed + k
        )
        successes += bool(system.in_bounds(done.states) and system.is_success(done))
        costs.append(float(np.nansum(system.cost_of(done.states)[1:])))
    return successes / rollouts, float(np.mean(costs))


def policy_scores(ctx, model, flat, starts, rollouts: int, act) -> dict:
    """The flat policy's ``sampled`` cost and ``model_success`` on the one-step ``model`` from
    ``starts``, and its :func:`real_success` and ``real_cost`` over ``rollouts``."""
    sampled = float(sampled_costs(model, ctx.system, ctx.policy, flat, starts)[0])
    ok = rollouts_succeed(model, ctx.system, ctx.policy, flat, starts)
    success, real_cost = real_success(ctx.system, ctx.policy, act, flat, rollouts)
    return {
        "sampled": round(sampled, 3),
        "model_success": float(np.mean(ok)),
        "real_success": success,
        "real_cost": round(real_cost, 3),
    }


def candidate_success(
    path, indices: list[int], rollouts: int, previous: bool = False
) -> list[dict]:
    """One entry per iteration of the ``residual`` run ``path`` (module docstring)."""
    entries = []
    with residual_run(path, Reporter(quiet=True)) as ctx:
        for it in iterations(ctx, indices):
            names, flats = _candidates(ctx, it)
            own = len(names)  # the iteration's own candidates; "previous" follows them
            if previous:
                names = [*names, "previous"]
                flats = np.vstack([flats, np.asarray(ravel_pytree(it.start)[0])])
            entries.append(_entry(ctx, it, names, flats, rollouts, own))
    return entries


def _entry(
    ctx, it: Iteration, names: list[str], flats: np.ndarray, rollouts: int, own: int
) -> dict:
    """The scores, successes and rules' picks of the candidates ``names``; the rules other
    than ``sampled_with_previous`` and ``best`` choose among the first ``own``."""
    system, gp = ctx.system, it.gp
    starts = system.sample_initial_states(
        np.random.default_rng(ctx.seed(it.index, "sampled")), SAMPLED_STARTS
    )
    model = simplified_model(it.learned.system.simplified_step)
    noise = 2.0 * np.asarray(observation_noise(gp.hyperparameters))  # the GP's noise variance
    mean_model = with_gp_mean(model, gp.dynamics, ctx.angles)
    model_success = [
        float(np.mean(rollouts_succeed(mean_model, system, ctx.policy, flat, starts)))
        for flat in flats
    ]
    scores = {
        "sampled": sampled_costs(mean_model, system, ctx.policy, flats, starts),
        "uncertain": np.asarray(
            _uncertain(
                model,
                gp.dynamics,
                jnp.asarray(noise),
                ctx.policy,
                jnp.asarray(flats),
                jnp.asarray(starts),
                ctx.cost,
                int(system.horizon),
                ctx.angles,
            )
        ),
    }
    act = jax.jit(ctx.policy.__call__)  # compiled once for every candidate
    real = [real_success(ctx.system, ctx.policy, act, flat, rollouts) for flat in flats]
    success = np.array([r[0] for r in real])
    picks = {rule: int(np.argmin(values[:own])) for rule, values in scores.items()}
    if own < len(names):
        picks["sampled_with_previous"] = int(np.argmin(scores["sampled"]))
    picks["best"] = int(np.argmax(success))
    return {
        "rollout": it.index,
        "candidates": [
            {
                "name": name,
                **{rule: round(float(values[i]), 3) for rule, values in scores.items()},
                "model_success": model_success[i],
                "real_success": float(success[i]),
                "real_cost": round(real[i][1], 3),
            }
            for i, name in enumerate(names)
        ],
        "rules": {
            rule: {"chosen": names[i], "real_success": float(success[i])}
            for rule, i in picks.items()
        },
    }


def main() -> None:
    parser = replay_arguments(__doc__.splitlines()[0])
    parser.add_argument("--real-rollouts", type=int, default=20, help="real rollouts a candidate")
    parser.add_argument(
        "--previous", action="store_true", help="score the policy that ran before as well"
    )
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    entries = candidate_success(args.run, indices, args.real_rollouts, args.previous)
    print_results({"benchmark": "candidate success", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
