"""Gradient search on sampled rollouts of the learned model, against ``residual``'s own search.

For each ``--rollouts`` index ``i`` of a ``residual`` run this rebuilds the
iteration's model from the run's files (``perf/_replay.py``) and runs L-BFGS,
from the policy that ran at ``i - 1`` (``previous``) and from the iteration's
replanned CMA-ES policy (``cma``), on a Monte Carlo estimate of ``J``:

* ``mean``: the mean cost of deterministic rollouts of the corrected model
  plus the GP's mean from ``--starts`` initial states drawn from
  ``N(mu_0, S_0)`` (the score of the learner's sampled choice);
* ``particles``: the same starts, with the GP's uncertainty drawn at every
  step (MC-PILCO's reparameterised particles, fixed draws, so the objective
  is a deterministic function of the policy):

  .. math::  x_{t+1} = f_W(x_t, u_t) + m_g(\\phi_t)
             + \\sqrt{\\sigma_g^2(\\phi_t) + \\sigma_n^2}\\,\\varepsilon_t .

``dJ/dtheta`` is exact by JAX through the whole rollout. Each result is
judged as ``perf/candidate_success.py`` judges the candidates of the
learner's choice: its mean cost on fresh starts of the learned model, and its
share of successes and mean cost on ``--real-rollouts`` rollouts of the real
system; the candidate the run chose is judged the same way beside it.

Usage::

    .venv/bin/python perf/particle_search.py RUN_DIR --rollouts 1 --real-rollouts 20
"""

from __future__ import annotations

import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from _output import print_results
from _replay import iterations, replay_arguments, residual_run
from candidate_success import _candidates, particle_costs, real_success
from jax.flatten_util import ravel_pytree

from simpilco.engine.residual import simplified_model
from simpilco.learners.initial_policy import _mean_costs, sampled_costs, unravel_flat
from simpilco.learners.model_fit import observation_noise
from simpilco.learners.optimisers import lbfgs
from simpilco.learners.progress import Reporter
from simpilco.learners.refinement import CONTINUATION_SCALES, refine_by_continuation
from simpilco.learners.replan import continuation_iterations
from simpilco.learners.residual import with_gp_mean


@partial(jax.jit, static_argnames=("policy", "horizon", "angles", "particles"))
def _objective(model, gp, noise, policy, flat, starts, saturating, horizon, angles, particles):
    """Mean summed cost of the rollouts from ``starts`` (module docstring) and its gradient."""

    def mean_cost(flat):
        if not particles:  # the sampled choice's own score
            mean_model = with_gp_mean(model, gp, angles)
            flats = flat[None]
            return _mean_costs(mean_model, policy, flats, starts, saturating, horizon, angles)[0]
        params = unravel_flat(policy)(flat)
        return particle_costs(
            model, gp, noise, policy, params, starts, 11, saturating, horizon, angles
        ).mean()

    return jax.value_and_grad(mean_cost)(flat)


class _Replayed:
    """One rebuilt iteration: its learned model, the starts of the objective, fresh starts."""

    def __init__(self, ctx, it, n_starts: int):
        self.ctx, self.it = ctx, it
        system = ctx.system
        self.horizon, self.angles = int(system.horizon), ctx.angles
        self.gp = it.gp.dynamics
        self.model = simplified_model(it.learned.system.simplified_step)
        self.noise = jnp.asarray(2.0 * np.asarray(observation_noise(it.gp.hyperparameters)))
        rng = np.random.default_rng(1000 + it.index)
        self.starts = jnp.asarray(system.sample_initial_states(rng, n_starts))
        self.fresh = jnp.asarray(system.sample_initial_states(rng, 1000))
        self.act = jax.jit(ctx.policy.__call__)

    def value_and_grad(self, flat, particles: bool):
        J, g = _objective(
            self.model,
            self.gp,
            self.noise,
            self.ctx.policy,
            jnp.asarray(flat),
            self.starts,
            self.ctx.cost,
            self.horizon,
            self.angles,
            particles,
        )
        return float(J), np.asarray(g)

    def model_costs(self, flats, starts) -> np.ndarray:
        """Mean cost of each flat policy on the corrected model plus the GP's mean from
        ``starts``: the sampled choice's score, without a gradient."""
        mean_model = with_gp_mean(self.model, self.gp, self.angles)
        return sampled_costs(mean_model, self.ctx.system, self.ctx.policy, flats, starts)

    def judged(self, flat, rollouts: int) -> dict:
        """Mean cost on the fresh starts of the model; real success and cost."""
        success, real_cost = real_success(
            self.ctx.system, self.ctx.policy, self.act, flat, rollouts
        )
        return {
            "model_cost_fresh": float(self.model_costs(flat, self.fresh)[0]),
            "real_success": success,
            "real_cost": real_cost,
        }

    def search(self, objective: str, origin: np.ndarray, iterations_: int) -> tuple:
        """The policy ``objective``'s search finds from ``origin``, and its record."""
        clock = time.perf_counter()
        if objective == "continuation":
            ctx = self.ctx
            stages = refine_by_continuation(
                self.it.learned.system,
                ctx.policy,
                origin,
                iterations=continuation_iterations(ctx.config.options),
                method=ctx.config.options.residual_moments,
                seed=ctx.seed(self.it.index, "refine"),
            )
            costs = self.model_costs(np.stack(stages), self.starts)
            best = int(np.argmin(costs))
            record = {"stage": CONTINUATION_SCALES[best], "value": float(costs[best])}
            return stages[best], record | {"seconds": time.perf_counter() - clock}
        particles = objective == "particles"
        start_value = self.value_and_grad(origin, particles)[0]
        compiled = time.perf_counter() - clock
        clock = time.perf_counter()
        opt = lbfgs(
            lambda flat: self.value_and_grad(flat, particles),
            np.asarray(origin),
            max_iterations=iterations_,
            restarts=1,
            seed=self.it.index,
        )
        record = {
            "start_value": start_value,
            "value": opt.value,
            "iterations": opt.iterations,
            "evaluations": opt.evaluations,
            "compile_seconds": compiled,
            "seconds": time.perf_counter() - clock,
        }
        return np.asarray(opt.x), record


def particle_search(path, indices, n_starts, iterations_, rollouts, searches) -> list[dict]:
    """One entry per iteration of the ``residual`` run ``path`` (module docstring)."""
    entries = []
    with residual_run(path, Reporter(quiet=True)) as ctx:
        for it in iterations(ctx, indices):
            replayed = _Replayed(ctx, it, n_starts)
            names, flats = _candidates(ctx, it)
            line = ctx.run.load_metrics()[it.index]
            chosen = line["replan"]["chosen"]
            origins = {
                "previous": np.asarray(ravel_pytree(it.start)[0]),
                "cma": flats[names.index("cma")],
            }
            entry = {
                "rollout": it.index,
                "gp_points": it.gp_points,
                "run_choice": {
                    "name": chosen,
                    "policy_seconds": line.get("seconds_policy"),
                    **replayed.judged(flats[names.index(chosen)], rollouts),
                },
                "searches": [],
            }
            for search in searches:
                objective, _, origin = search.partition("@")
                found, record = replayed.search(objective, origins[origin], iterations_)
                entry["searches"].append(
                    {
                        "objective": objective,
                        "from": origin,
                        **record,
                        **replayed.judged(found, rollouts),
                    }
                )
            entries.append(entry)
    return entries


def main() -> None:
    parser = replay_arguments(__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=100, help="initial states of the objective")
    parser.add_argument("--iterations", type=int, default=150, help="L-BFGS iterations")
    parser.add_argument("--real-rollouts", type=int, default=20, help="real rollouts a policy")
    parser.add_argument(
        "--searches",
        default="mean@previous,particles@previous,mean@cma,particles@cma,continuation@previous",
        help="OBJECTIVE@START: mean, particles or continuation; previous or cma",
    )
    args = parser.parse_args()
    indices = [int(i) for i in args.rollouts.split(",")]
    entries = particle_search(
        args.run,
        indices,
        args.starts,
        args.iterations,
        args.real_rollouts,
        args.searches.split(","),
    )
    print_results({"benchmark": "particle search", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
