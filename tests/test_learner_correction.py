"""The ``residual`` learner's fitted force (:mod:`simpilco.learners.correction`):
the forced step, the fit against the physics it should recover, the loop's records."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from random_pushes import random_rollouts
from tiny_budgets import TINY_RESIDUAL

from simpilco.errors import ConfigError
from simpilco.learners import LearnerConfig, learn, resume
from simpilco.learners.compile_watch import compilations
from simpilco.learners.correction import CorrectedSystem, corrected_step, fit_correction
from simpilco.learners.refinement import CONTINUATION_SCALES
from simpilco.learners.replan import SAMPLED_STARTS
from simpilco.systems import LearningSystem, get_system

# Basis b(x, u) of the cart-pole: [x_c, dx_c, dtheta, u, sin theta, cos theta, 1].
CART_POSITION, CART_VELOCITY = 0, 1


def _constant(value):
    return lambda _x, _u: jnp.array([value])


def test_forced_step_adds_an_unclipped_force_to_the_clipped_control():
    system = get_system("cartpole-band/k25")
    x = jnp.array([0.3, -0.2, 1.0, 2.0])
    np.testing.assert_array_equal(
        system.simplified_step_forced(x, 3.0, _constant(0.0)), system.simplified_step(x, 3.0)
    )
    np.testing.assert_allclose(
        system.simplified_step_forced(x, 3.0, _constant(4.0)), system.simplified_step(x, 7.0)
    )
    # 20 + 5 exceeds u_max = 10: the control is clipped to 10, the force is not.
    forced = system.simplified_step_forced(x, 20.0, _constant(5.0))
    assert not np.allclose(forced, system.simplified_step(x, 15.0))
    np.testing.assert_allclose(forced, system.simplified_step_forced(x, 10.0, _constant(5.0)))


@pytest.mark.parametrize("k", [25.0, 50.0, 120.0])
def test_the_band_as_a_fitted_force_is_the_real_system(k):
    """``d_W = -k x_c`` acting along the integration is the band itself: the
    corrected step is the real system's noise-free step (same RK4 sub-steps), and
    over 40 steps the cart's oscillation keeps its size. Held over each period
    instead, the same force pumps the oscillation up (the model of version 0.1.0's first runs)."""
    system = get_system("cartpole-band/k50", k=k)
    W = np.zeros((7, 1))
    W[CART_POSITION, 0] = -k
    band = CorrectedSystem(system, W)
    rng = np.random.default_rng(2)
    for _ in range(5):
        x, u = rng.standard_normal(4), rng.uniform(-10, 10, 1)
        np.testing.assert_allclose(
            band.simplified_step(jnp.asarray(x), jnp.asarray(u)),
            system._real_step(x, u),
            rtol=1e-10,
            atol=1e-12,
        )
    x0, controls = jnp.array([0.2, 0.0, 0.0, 0.0]), jnp.zeros((40, 1))
    amplitude = np.abs(np.asarray(band.simplified_trajectory(x0, controls))[:, 0]).max()
    assert amplitude < 0.21
    held = CorrectedSystem(system, W, held=True).simplified_trajectory(x0, controls)
    assert np.nanmax(np.abs(np.asarray(held)[:, 0])) > 2 * 0.2  # k = 120: it diverges


def test_fit_recovers_the_band_stiffness_and_explains_the_errors():
    """The band pulls the cart with -k x_c: the fitted force's cart-position
    coefficient is -k within 10 %, and the one-step errors of the corrected model
    are at least 5 times smaller in the cart's velocity and the pole's."""
    for name, k in (("cartpole-band/k25", 25.0), ("cartpole-band/k50", 50.0)):
        system = get_system(name)
        fit = fit_correction(system, random_rollouts(system, 2, seed=1))
        assert fit.weights.shape == (7, 1)
        assert fit.weights[CART_POSITION, 0] == pytest.approx(-k, rel=0.1)
        assert np.all(fit.error_std_after[1:3] < fit.error_std_before[1:3] / 5.0)


def test_a_second_fit_of_the_same_shapes_compiles_nothing():
    """Each learned iteration fits the force to new rollouts of the same length: its programs
    take the data as arguments, so a second fit (other data, the same shapes) reuses them."""
    system = get_system("cartpole-band/k25")
    fit_correction(system, random_rollouts(system, 1, seed=1))
    with compilations() as compiled:
        fit_correction(system, random_rollouts(system, 1, seed=2))
    assert compiled == []


def _one_step_errors(system, weights, rollout):
    step = jax.vmap(lambda x, u: corrected_step(system, weights, x, u))
    return rollout.states[1:] - np.asarray(step(rollout.states[:-1], rollout.controls))


def test_a_force_fitted_where_the_control_barely_varied_does_not_extrapolate_past_the_data():
    """Gymnasium's MountainCarContinuous with a model whose hill is too gentle. A policy
    that pushes at u in [0.986, 1], a little less where the hill is steep (as a learned
    policy near saturation does), leaves the coefficient of u and the constant apart
    undetermined; a force fitted on its rollout once took 28.9 u - 28.8, which made the
    model's one-step errors 29-33 times those of no force on a rollout pushing at -1."""
    pytest.importorskip("gymnasium")
    system = get_system("mountain-car")
    rng = np.random.default_rng(0)
    forward = system.real_rollout(lambda x: np.array([1.0 - 0.007 * (1 + np.cos(3 * x[0]))]), 0)
    backward = system.real_rollout(lambda _x: np.array([-1.0 + 0.02 * rng.random()]), seed=1)
    fit = fit_correction(system, [(forward.states, forward.controls)])
    assert np.all(fit.error_std_after < fit.error_std_before / 2)  # it explains its own data
    moving = np.abs(backward.states[1:, 1]) > 0  # not yet held at the goal
    corrected = _one_step_errors(system, fit.weights, backward)[moving]
    uncorrected = _one_step_errors(system, np.zeros_like(fit.weights), backward)[moving]
    assert np.all(corrected.std(0) < uncorrected.std(0))


def test_fit_on_an_exact_simplified_model_is_close_to_no_force():
    """``cartpole`` (no band, no model error): the simplified model is the real one
    up to measurement noise, so the force is small next to a band's (25 N/m at
    0.5 m: 12.5 N) and the errors barely change."""
    system = get_system("cartpole")
    data = random_rollouts(system, 2, seed=2)
    fit = fit_correction(system, data)
    states = np.concatenate([s[:-1] for s, _ in data])
    controls = np.concatenate([c for _, c in data])
    corrected = CorrectedSystem(system, fit.weights)
    forces = np.array(
        [
            np.asarray(corrected.simplified_step(x, u)) - np.asarray(system.simplified_step(x, u))
            for x, u in zip(states[:20], controls[:20], strict=True)
        ]
    )
    assert np.abs(forces).max() < 0.05  # change of the next state: noise-sized (std 0.01)
    np.testing.assert_allclose(fit.error_std_after, fit.error_std_before, rtol=0.2)


def test_corrected_system_with_no_force_is_the_system():
    system = get_system("cartpole-band/k25")
    corrected = CorrectedSystem(system, np.zeros((7, 1)))
    x = jnp.array([0.1, 0.2, -0.3, 3.0])
    np.testing.assert_allclose(corrected.simplified_step(x, 2.0), system.simplified_step(x, 2.0))
    controls = jnp.ones((5, 1))
    np.testing.assert_allclose(
        corrected.simplified_trajectory(x, controls), system.simplified_trajectory(x, controls)
    )
    assert corrected.horizon == system.horizon and corrected.goal_state is system.goal_state


def test_corrected_models_of_one_system_differ_only_in_their_traced_weights():
    """Every fit's ``f_W`` has one static part, so compiled programs are shared, and
    through a jitted call it is ``Phi(x, u + b(x, u) W)`` with ``b`` written out here."""
    system = get_system("cartpole-band/k25")
    W = np.array([[-24.0], [-1.0], [0.1], [0.2], [-0.3], [0.05], [0.4]])
    zero = CorrectedSystem(system, np.zeros((7, 1))).simplified_step
    fitted = CorrectedSystem(system, W).simplified_step
    leaves, tree = jax.tree_util.tree_flatten(fitted)
    assert tree == jax.tree_util.tree_flatten(zero)[1]
    np.testing.assert_array_equal(leaves[0], W)
    x, u = jnp.array([0.3, -0.2, 1.0, 2.0]), jnp.array([4.0])

    def force(xi, ui):
        b = jnp.stack([xi[0], xi[1], xi[2], ui[0], jnp.sin(xi[3]), jnp.cos(xi[3]), 1.0])
        return b @ jnp.asarray(W)

    expected = system.simplified_step_forced(x, u, force)
    step = jax.jit(lambda model, x, u: model(x, u))
    np.testing.assert_allclose(step(fitted, x, u), expected, rtol=1e-12)


_TINY_RUN = {**TINY_RESIDUAL, "confirm_rollouts": 1, "max_rollouts": 2}
"""One residual run on ``pendulum-spring/k100``: the CMA-ES start and one replanned iteration."""


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """The run of :data:`_TINY_RUN` (seed 0, default options: the sampled replan) and its
    metrics lines, shared by the tests that read it."""
    out = tmp_path_factory.mktemp("residual") / "run"
    result = learn("pendulum-spring/k100", "residual", 0, out, **_TINY_RUN)
    lines = [json.loads(s) for s in (out / "metrics.jsonl").read_text().splitlines()]
    return result, lines


def test_residual_run_on_a_tiny_budget(tiny_run):
    """The loop wiring: CMA-ES start, one residual-GP iteration, the records of both."""
    result, lines = tiny_run
    assert [m["kind"] for m in lines] == ["initial", "policy"]
    assert np.isfinite(lines[1]["predicted_J"]) and lines[1]["n_train"] == 10
    assert result.summary["learner"] == "residual"
    with np.load(result.run_dir / "policies" / "policy_001.npz") as z:
        assert z["predicted_means"].shape == (11, 2)


@pytest.mark.slow
def test_a_run_predicted_again_from_its_files_reproduces_what_it_saved(tiny_run):
    """perf/repredict.py rebuilds an iteration's model from the run directory alone: the
    variant the run was made with gives back its saved J and its recorded coverage."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from repredict import repredict_run

    result, lines = tiny_run
    (row,) = repredict_run(Path(result.run_dir))
    assert row["as_run_J"]["variant"] == "noisy"  # the default: the policy sees measurements
    assert row["noisy"]["J"] == pytest.approx(row["as_run_J"]["saved"], abs=2e-3)
    assert row["noisy"]["observed"] == pytest.approx(lines[1]["coverage_2sigma"], abs=1e-4)


def test_an_iteration_replayed_from_its_files_repeats_its_search(tiny_run):
    """perf/replan_profile.py rebuilds an iteration (force, GP, start policy) from the run
    directory and repeats its policy search: the same choice and the same predicted J, with
    the time of each part of the search."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from replan_profile import FIRST_PART, replay

    result, lines = tiny_run
    (entry,) = replay(Path(result.run_dir), [1])
    assert entry["chosen"] == lines[1]["replan"]["chosen"]
    assert entry["predicted_J"] == pytest.approx(lines[1]["predicted_J"], rel=1e-9)
    parts = entry["parts"]
    assert {FIRST_PART, "CMA-ES on the corrected model", "choosing on sampled rollouts"} <= set(
        parts
    )
    assert parts["CMA-ES on the corrected model"]["progress_steps"] > 0
    assert sum(p["seconds"] for p in parts.values() if p["seconds"]) <= (
        entry["policy_search_seconds"] + parts["GP training"]["seconds"] + 1.0
    )


def test_the_continuation_replayed_from_its_files_scores_as_the_run_did(tiny_run):
    """perf/continuation_budget.py with the run's own budget repeats the iteration's CMA-ES
    search and continuation: each stage's sampled cost is the one the run recorded."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from continuation_budget import budgets

    result, lines = tiny_run
    (entry,) = budgets(Path(result.run_dir), [1], ["run", "1e-4,1:1"])
    recorded = lines[1]["replan"]["sampled_costs"]
    expected = [recorded[f"continuation_{s:g}"] for s in CONTINUATION_SCALES]
    assert entry["variants"]["run"]["stage_costs"] == pytest.approx(expected, abs=1e-3)
    assert entry["cma_sampled_cost"] == pytest.approx(recorded["cma"], abs=1e-3)
    assert len(entry["variants"]["1e-4,1:1"]["stage_costs"]) == 2


def test_the_candidates_of_the_sampled_choice_are_saved_and_scored_again(tiny_run):
    """Every candidate of the sampled choice is in the iteration's policy file, in the order of
    ``sampled_costs``, the one run among them; ``perf/candidate_success.py`` reads them from
    there and scores them again as the run did, then on the real system."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from candidate_success import candidate_success

    result, lines = tiny_run
    replan = lines[1]["replan"]
    with np.load(result.run_dir / "policies" / "policy_001.npz") as z:
        candidates = z["candidate_params"]
        ran = np.concatenate([z[k].ravel() for k in ("centres", "targets", "log_lengthscales")])
    names = list(replan["sampled_costs"])
    assert candidates.shape[0] == len(names)
    np.testing.assert_array_equal(candidates[names.index(replan["chosen"])], ran)
    (entry,) = candidate_success(Path(result.run_dir), [1], rollouts=2)
    scored = {c["name"]: c for c in entry["candidates"]}
    assert list(scored) == names
    for name, recorded in replan["sampled_costs"].items():
        assert scored[name]["sampled"] == pytest.approx(recorded, abs=1e-3)
        assert scored[name]["real_success"] in (0.0, 0.5, 1.0)  # of 2 rollouts
        assert np.isfinite(scored[name]["uncertain"])
        share = scored[name]["model_success"] * SAMPLED_STARTS  # of the sampled rollouts
        assert 0 <= share <= SAMPLED_STARTS and share == pytest.approx(round(share))
    assert entry["rules"]["sampled"]["chosen"] == replan["chosen"]
    best = max(c["real_success"] for c in entry["candidates"])
    assert entry["rules"]["best"]["real_success"] == best


@pytest.mark.slow
def test_the_particle_search_scores_as_the_sampled_choice_with_exact_gradients(tiny_run):
    """perf/particle_search.py's ``mean`` objective, built from the replayed iteration, is the
    sampled choice's score of the same model and starts
    (:func:`~simpilco.learners.initial_policy.sampled_costs`); the gradient of both
    objectives, GP mean and particles, matches central differences."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from _replay import iterations, residual_run
    from jax.flatten_util import ravel_pytree
    from particle_search import _Replayed

    from simpilco.learners.initial_policy import sampled_costs
    from simpilco.learners.progress import Reporter
    from simpilco.learners.residual import with_gp_mean

    result, _ = tiny_run
    with residual_run(Path(result.run_dir), Reporter(quiet=True)) as ctx:
        (it,) = iterations(ctx, [1])
        replayed = _Replayed(ctx, it, n_starts=8)
        flat = np.asarray(ravel_pytree(it.start)[0])
        model = with_gp_mean(it.learned.system.simplified_step, it.gp.dynamics, ctx.angles)
        score = sampled_costs(model, ctx.system, ctx.policy, flat, replayed.starts)[0]
        assert replayed.value_and_grad(flat, particles=False)[0] == pytest.approx(score, rel=1e-9)
        direction = np.random.default_rng(3).standard_normal(flat.shape)
        h = 1e-5
        for particles in (False, True):
            _, grad = replayed.value_and_grad(flat, particles)
            up = replayed.value_and_grad(flat + h * direction, particles)[0]
            down = replayed.value_and_grad(flat - h * direction, particles)[0]
            assert grad @ direction == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-7)


@pytest.mark.slow
def test_the_replans_search_repeated_from_its_files_finds_what_the_run_found(tiny_run):
    """perf/replan_objective.py with the learner's own objective repeats the iteration's
    CMA-ES search (the cost the run recorded); on the model with the GP mean it scores from
    the sampled choice's starts; the run's next, not yet made, rollout can be rebuilt too."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from replan_objective import replan_objectives

    result, lines = tiny_run
    own, with_mean = replan_objectives(
        Path(result.run_dir), 1, [("corrected", 16, 0), ("gp-mean", 4, 0)], real_rollouts=2
    )
    assert own["cost"] == pytest.approx(lines[1]["replan"]["cma_cost"], rel=1e-9)
    for entry in (own, with_mean):
        share = entry["model_success"] * SAMPLED_STARTS
        assert share == pytest.approx(round(share)) and entry["real_success"] in (0.0, 0.5, 1.0)
    (following,) = replan_objectives(Path(result.run_dir), 2, [("corrected", 4, 6)], 1)
    assert np.isfinite(following["cost"]) and following["generations"] <= 6


def test_residual_iteration_records_the_force(tiny_run):
    result, lines = tiny_run
    it = lines[1]
    assert np.asarray(it["correction"]["weights"]).shape == (5, 1)  # [dtheta, u, sin, cos, 1]
    with np.load(result.run_dir / "policies" / "policy_001.npz") as z:
        np.testing.assert_allclose(z["correction_weights"], it["correction"]["weights"])


@pytest.mark.slow
def test_predicted_replan_runs_the_lower_predicted_of_the_two_searches(tmp_path):
    out = tmp_path / "run"
    learn("pendulum-spring/k100", "residual", 0, out, **{**_TINY_RUN, "replan_select": "predicted"})
    lines = [json.loads(s) for s in (out / "metrics.jsonl").read_text().splitlines()]
    it = lines[1]
    assert it["replan"]["chosen"] in ("warm", "replan")
    assert it["predicted_J"] == min(it["replan"]["J_warm"], it["replan"]["J_replan"])
    # the refinement keeps the better of the CMA-ES policy and its L-BFGS result
    assert it["replan"]["refine_J_after"] <= it["replan"]["refine_J_before"]


def test_the_replanned_search_gets_the_extension_asked_for(tmp_path, monkeypatch):
    """``replan_extension`` reaches the replan's CMA-ES (the first search gets none)."""
    from simpilco.learners import replan as replan_module

    seen = []

    class ExtensionSeenError(Exception):
        """The extension is all this needs."""

    def spy(ctx, cma, system, index, extension=0):
        seen.append(extension)
        raise ExtensionSeenError

    monkeypatch.setattr(replan_module, "cma_search", spy)
    with pytest.raises(ExtensionSeenError):
        learn("pendulum-spring/k100", "residual", 0, tmp_path / "run",
              **{**_TINY_RUN, "replan_extension": 7})  # fmt: skip
    assert seen == [7]


def test_sampled_replan_runs_the_candidate_with_the_lowest_sampled_cost(tiny_run):
    result, lines = tiny_run
    replan = lines[1]["replan"]
    names = ["cma", *(f"continuation_{s:g}" for s in CONTINUATION_SCALES), "replan", "warm"]
    assert list(replan["sampled_costs"]) == names
    assert 0 < replan["cma_generations"] <= TINY_RESIDUAL["replan_generations"]
    assert lines[0]["cma_generations"] > TINY_RESIDUAL["replan_generations"]
    assert replan["chosen"] == min(names, key=replan["sampled_costs"].get)
    assert lines[1]["predicted_J"] == replan["J_chosen"]
    parts = ["seconds_lbfgs_warm", "cma_seconds", "seconds_continuation", "seconds_lbfgs_replan",
             "seconds_sampled"]  # fmt: skip
    seconds = [replan[key] for key in parts]
    assert min(seconds) > 0
    assert sum(seconds) <= lines[1]["seconds_policy"]  # the parts of the policy search
    with np.load(result.run_dir / "policies" / "policy_001.npz") as z:
        assert float(z["predicted_J"]) == replan["J_chosen"]


def test_the_first_learned_iteration_offers_the_first_policy_as_it_is(tiny_run):
    """The sampled choice's ``warm`` candidate of the first learned iteration is the first
    policy itself (``reference.npz``'s ``theta``), not L-BFGS from it."""
    result, lines = tiny_run
    replan = lines[1]["replan"]
    names = list(replan["sampled_costs"])
    with np.load(result.run_dir / "policies" / "policy_001.npz") as z:
        warm = z["candidate_params"][names.index("warm")]
    with np.load(result.run_dir / "reference.npz") as z:
        np.testing.assert_array_equal(warm, z["theta"])


@pytest.mark.parametrize(
    ("index", "warm_from_first", "refined"), [(1, False, False), (1, True, True), (2, False, True)]
)
def test_the_previous_policy_is_refined_unless_it_is_the_first(
    monkeypatch, index, warm_from_first, refined
):
    """L-BFGS from the previous policy runs in every learned iteration but the first, and in
    the first too with ``warm_from_first``; otherwise the first policy is evaluated only."""
    from types import SimpleNamespace

    from simpilco.learners.policy_search import SearchResult
    from simpilco.learners.replan import Replanned
    from simpilco.learners.strategies import residual as strategy

    calls = []
    found = SearchResult(1.0, "params", None)

    def fake(name):
        return lambda *args: calls.append(name) or found

    monkeypatch.setattr(strategy, "lbfgs_search", fake("lbfgs"))
    monkeypatch.setattr(strategy, "evaluate", fake("evaluate"))
    record = {"J_replan": 1.0, "J_warm": 1.0, "chosen": "warm"}
    monkeypatch.setattr(strategy, "replan", lambda *args: Replanned(args[3], record))
    config = LearnerConfig.build(
        learner="residual", noisy_observations=False, warm_from_first=warm_from_first
    )
    ctx = SimpleNamespace(config=config, reporter=SimpleNamespace(update=lambda _: None))
    learned = SimpleNamespace(model=None)
    gp = SimpleNamespace(dynamics=None)
    improvement = strategy.Residual().improve(ctx, learned, gp, "start", index)
    assert calls == ["lbfgs" if refined else "evaluate"]
    assert improvement.result is found
    assert ("L-BFGS from the previous policy" in improvement.log) == refined


@pytest.mark.slow
def test_continuing_every_run_offers_each_runs_candidates_and_replays_so(tiny_run, tmp_path):
    """With ``replan_continue = "every"`` each of the replan's 3 CMA-ES runs offers its policy
    and its continuation, the checked run's first and as in the default run;
    perf/continue_every_run.py, replayed on the default run, finds the same candidates."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from _replay import iterations, residual_run
    from continue_every_run import every_run

    from simpilco.learners.progress import Reporter

    default, default_lines = tiny_run
    out = tmp_path / "every"
    learn("pendulum-spring/k100", "residual", 0, out, **{**_TINY_RUN, "replan_continue": "every"})
    replan = json.loads((out / "metrics.jsonl").read_text().splitlines()[1])["replan"]
    costs = replan["sampled_costs"]
    stages = ["cma", *(f"continuation_{s:g}" for s in CONTINUATION_SCALES)]
    names = [f"{stage}{run}" for run in ("", "_run2", "_run3") for stage in stages]
    assert list(costs) == [*names, "replan", "warm"]
    assert replan["chosen"] == min(costs, key=costs.get)
    recorded = default_lines[1]["replan"]["sampled_costs"]
    assert {k: costs[k] for k in recorded} == pytest.approx(recorded, rel=1e-9)
    with residual_run(Path(default.run_dir), Reporter(quiet=True)) as ctx:
        (it,) = iterations(ctx, [1])
        entry = every_run(ctx, it, real_rollouts=2)
    assert entry["candidates"] == len(costs)
    assert entry["every"]["sampled"] == pytest.approx(min(costs.values()), abs=1e-3)
    assert entry["chosen"]["sampled"] == pytest.approx(min(recorded.values()), abs=1e-3)


def test_correction_options_are_checked_and_older_runs_keep_their_model():
    with pytest.raises(ConfigError, match="replan_select must be one of predicted, sampled"):
        LearnerConfig.build(learner="residual", replan_select="best")
    choices = "auto, force, parameters, none"
    with pytest.raises(ConfigError, match=f"correction must be one of {choices}"):
        LearnerConfig.build(learner="residual", correction="spring")
    with pytest.raises(ConfigError, match="replan must be true or false"):
        LearnerConfig.build(learner="residual", replan="yes")
    with pytest.raises(ConfigError, match="held_force must be true or false"):
        LearnerConfig.build(learner="residual", held_force=1)
    # config.json files of version 0.1.0 written before each option existed
    old = LearnerConfig.from_dict({"learner": "residual"}).options
    assert (old.correction, old.replan) == ("none", False)
    assert old.replan_generations == 0  # replanned with the first search's budget
    assert not old.noisy_observations  # its policies acted on the latent state
    with_force = LearnerConfig.from_dict({"learner": "residual", "correction": "force"}).options
    assert with_force.held_force
    unheld = LearnerConfig.from_dict({"learner": "residual", "held_force": False}).options
    assert unheld.replan_select == "predicted"
    assert unheld.warm_from_first  # refined the first policy by L-BFGS too
    default = LearnerConfig.build(learner="residual").options
    assert (default.correction, default.replan) == ("auto", True)
    assert not default.held_force
    assert default.replan_select == "sampled"
    assert default.noisy_observations
    assert default.replan_continue == "chosen"
    assert not default.warm_from_first
    with pytest.raises(ConfigError, match="replan_continue must be one of chosen, every"):
        LearnerConfig.build(learner="residual", replan_continue="all")
    with pytest.raises(ConfigError, match="noisy_observations must be true or false"):
        LearnerConfig.build(learner="residual", noisy_observations="maybe")


def test_residual_with_the_force_resumes_to_the_same_result(tiny_run, tmp_path):
    """A run stopped after its first rollout and resumed fits the same force and
    runs the same policy as an uninterrupted one."""
    a, _ = tiny_run
    learn("pendulum-spring/k100", "residual", 0, tmp_path / "b", **{**_TINY_RUN, "max_rollouts": 1})
    b = resume(tmp_path / "b", quiet=True, max_rollouts=2)
    name = "policies/policy_001.npz"
    with np.load(a.run_dir / name) as x, np.load(b.run_dir / name) as y:
        for key in ("centres", "targets", "correction_weights"):
            np.testing.assert_array_equal(x[key], y[key])


def test_the_corrected_system_wraps_the_systems_model_and_declares_the_learning_interface():
    system = get_system("cartpole-band/k25")
    rng = np.random.default_rng(0)
    weights = rng.normal(size=(7, 1))  # [x, dx, dtheta, u, sin, cos, 1] -> force
    corrected = CorrectedSystem(system, weights)
    assert isinstance(corrected, LearningSystem)
    assert corrected.task is system.task and corrected.real is system.real
    x, u = rng.normal(size=4), np.array([1.5])
    expected = corrected_step(system, weights, x, u)
    np.testing.assert_array_equal(corrected.simplified_step(x, u), expected)
    np.testing.assert_array_equal(corrected.model.step(x, u), expected)
    zero = corrected.simplified_step_forced(x, u, lambda xi, ui: jnp.zeros(1))
    np.testing.assert_allclose(zero, expected, rtol=1e-14, atol=1e-14)
    push = corrected.simplified_step_forced(x, u, lambda xi, ui: jnp.full(1, 2.0))
    shifted = corrected_step(system, weights + np.eye(7)[-1:].T * 2.0, x, u)
    np.testing.assert_allclose(push, shifted, rtol=1e-12, atol=1e-12)
