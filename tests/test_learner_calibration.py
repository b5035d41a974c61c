"""``residual`` with ``correction = "parameters"``: the simplified model's masses and lengths
refitted with the force (:mod:`simpilco.learners.correction`), judged against the real
system's own parameters."""

from __future__ import annotations

import json
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from random_pushes import random_rollouts
from tiny_budgets import TINY_RESIDUAL

from simpilco.errors import ConfigError
from simpilco.learners import LearnerConfig, learn
from simpilco.learners.correction import CorrectedSystem, Correction, fit_correction
from simpilco.learners.correction_choice import AUTO_SHARE, unexplained_share
from simpilco.learners.strategies.residual import Residual
from simpilco.systems import CalibratableSystem, get_system


def _error_spread(corrected: CorrectedSystem, trajectory) -> np.ndarray:
    states, controls = trajectory
    predicted = jax.vmap(corrected.simplified_step)(jnp.asarray(states[:-1]), jnp.asarray(controls))
    return np.std(states[1:] - np.asarray(predicted), axis=0)


def test_calibration_recovers_the_real_masses_and_length():
    """On ``cartpole-mismatch/k25`` the simplified model has the masses 0.65 and 0.375 kg and
    the length 0.625 m, the real system 0.5 each: fitted to one rollout, the scales come
    within 10 % of the real values, and on another rollout the pole's errors shrink well
    below those of the force alone, which cannot express them."""
    system = get_system("cartpole-mismatch/k25")
    assert isinstance(system, CalibratableSystem)
    assert system.scale_values != tuple(getattr(system.config, n) for n in system.scale_parameters)
    fit, held_out = random_rollouts(system, 2, seed=3)
    calibrated = fit_correction(system, [fit], calibrate=True)
    assert [name for name, _ in calibrated.parameters] == ["m_cart", "m_pole", "l"]
    for name, value in calibrated.parameters:
        assert value == pytest.approx(getattr(system.config, name), rel=0.1), name
    force_only = fit_correction(system, [fit])
    assert force_only.parameters == () and force_only.log_scales.shape == (0,)
    with_scales = _error_spread(
        CorrectedSystem(system, calibrated.weights, log_scales=calibrated.log_scales), held_out
    )
    without = _error_spread(CorrectedSystem(system, force_only.weights), held_out)
    dtheta = 2
    assert with_scales[dtheta] < 0.5 * without[dtheta]


def test_zero_scales_are_the_simplified_model_and_a_scale_multiplies_its_parameter():
    system = get_system("cartpole-mismatch/k25")
    weights = np.random.default_rng(0).normal(scale=0.1, size=(7, 1))
    x, u = jnp.array([0.3, -0.2, 1.0, 2.0]), jnp.array([3.0])
    np.testing.assert_allclose(  # equal up to rounding: the scaled parameters are traced
        CorrectedSystem(system, weights, log_scales=np.zeros(3)).simplified_step(x, u),
        CorrectedSystem(system, weights).simplified_step(x, u),
        rtol=1e-14,
    )
    doubled = system.rescaled_model(jnp.array([0.0, 0.0, np.log(2.0)])).params
    assert float(doubled.l) == pytest.approx(2 * system.model.params.l)
    assert float(doubled.m_cart) == pytest.approx(system.model.params.m_cart)


def test_a_system_without_physical_scales_is_refused_before_any_rollout(tmp_path):
    user = get_system("mountain-car")
    assert not isinstance(user, CalibratableSystem)
    with pytest.raises(ConfigError, match="declares none.*use correction = 'auto'"):
        fit_correction(user, random_rollouts(user, 1, seed=0), calibrate=True)
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match="correction = 'parameters'"):
        learn("mountain-car", "residual", 0, out, quiet=True, correction="parameters")
    assert not out.exists()  # no run directory: nothing to clean up or to resume


def test_the_residual_model_carries_the_scales_it_fitted_into_its_records():
    system = get_system("cartpole-mismatch/k25")
    config = LearnerConfig.build(learner="residual", correction="parameters")
    records = [SimpleNamespace(trajectory=t) for t in random_rollouts(system, 1, seed=5)]
    learned = Residual().learn_model(SimpleNamespace(config=config, system=system), None, records)
    correction = learned.metrics["correction"]
    assert [name for name, _ in correction["parameters"]] == ["m_cart", "m_pole", "l"]
    np.testing.assert_array_equal(learned.arrays["correction_log_scales"], correction["log_scales"])
    stored = CorrectedSystem.from_arrays(system, learned.arrays)
    x, u = jnp.array([0.1, 0.5, -2.0, 3.0]), jnp.array([4.0])
    np.testing.assert_array_equal(
        stored.simplified_step(x, u), learned.system.simplified_step(x, u)
    )
    without = CorrectedSystem.from_arrays(
        system, {"correction_weights": learned.arrays["correction_weights"]}
    )
    assert not np.allclose(without.simplified_step(x, u), stored.simplified_step(x, u))


@pytest.mark.parametrize(
    ("name", "scales"),
    [
        ("cartpole-mismatch/k25", ["m_cart", "m_pole", "l"]),  # masses and length wrong
        ("cartpole-band/k50", []),  # masses and length right, a band the force expresses
        ("mountain-car", []),  # no scales named
    ],
)
def test_auto_refits_the_scales_where_the_simplified_model_has_them_wrong(name, scales):
    """``correction = "auto"`` keeps the refitted masses and lengths where the simplified
    model's are wrong and the force alone where they are right or not named; ``"parameters"``
    would be refused on ``mountain-car``."""
    config = LearnerConfig.build(learner="residual", correction="auto")
    system = get_system(name)
    Residual().check(config, system)
    records = [SimpleNamespace(trajectory=t) for t in random_rollouts(system, 1, seed=5)]
    learned = Residual().learn_model(SimpleNamespace(config=config, system=system), None, records)
    fitted, choice = learned.metrics["correction"], learned.metrics["correction_choice"]
    assert [scale for scale, _ in fitted["parameters"]] == scales
    assert choice["chosen"] == ("parameters" if scales else "force")
    if isinstance(system, CalibratableSystem):  # both fits made and recorded
        kept = choice["unexplained_parameters"] <= AUTO_SHARE * choice["unexplained_force"]
        assert kept == bool(scales)


def test_a_coordinate_the_model_gets_exactly_does_not_swamp_the_share_left():
    """``u`` averages each coordinate's remaining share of the uncorrected error variance; a
    coordinate with no error before the fit (rounding noise after it) counts as none left,
    as the fit's own scaling has it, instead of dividing by zero."""
    fitted = Correction(
        weights=np.zeros((1, 1)),
        error_std_before=np.array([2.0, 0.0]),
        error_std_after=np.array([1.0, 1e-16]),
        log_scales=np.zeros(0),
        parameters=(),
    )
    assert unexplained_share(fitted) == pytest.approx((0.25 + 0.0) / 2)


@pytest.mark.slow
def test_a_calibrated_run_records_the_scales_it_ran(tmp_path):
    out = tmp_path / "run"
    options = {**TINY_RESIDUAL, "confirm_rollouts": 1, "max_rollouts": 2}
    learn("pendulum-mismatch/k100", "residual", 0, out, correction="parameters", **options)
    line = json.loads((out / "metrics.jsonl").read_text().splitlines()[1])
    names = [name for name, _ in line["correction"]["parameters"]]
    assert names == ["m", "l"]
    system = get_system("pendulum-mismatch/k100")
    with np.load(out / "policies" / "policy_001.npz") as stored:
        np.testing.assert_allclose(
            stored["correction_log_scales"], line["correction"]["log_scales"]
        )
        corrected = CorrectedSystem.from_arrays(system, stored)
    fitted = dict(line["correction"]["parameters"])
    rescaled = system.rescaled_model(corrected.log_scales).params
    assert float(rescaled.l) == pytest.approx(fitted["l"])
