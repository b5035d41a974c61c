"""Named configurations, overrides and the validation of every config field."""

import dataclasses
import math

import numpy as np
import pytest

from simpilco.errors import ConfigError, UnknownSystemError
from simpilco.systems import (
    CartPoleBandConfig,
    PendulumSpringConfig,
    System,
    get_system,
    system_names,
)

# (name, k, u_max, dt, T) from the thesis §4.1/§4.2 and PILCO's defaults.
THESIS = [
    ("pendulum", 0.0, 2.5, 0.1, 4.0),
    ("pendulum-spring/k100", 100.0, 5.0, 0.1, 4.0),
    ("pendulum-spring/k200", 200.0, 15.0, 0.05, 4.0),
    ("pendulum-spring/k500", 500.0, 25.0, 0.0125, 2.0),
    ("cartpole", 0.0, 10.0, 0.1, 4.0),
    ("cartpole-band/k25", 25.0, 10.0, 0.1, 4.0),
    ("cartpole-band/k50", 50.0, 15.0, 0.1, 4.0),
    ("cartpole-band/k120", 120.0, 15.0, 0.05, 4.0),
]


def test_system_names_are_the_thesis_configurations_then_the_mismatch_ones():
    assert system_names() == [row[0] for row in THESIS] + [
        "pendulum-mismatch/k100",
        "cartpole-mismatch/k25",
    ]


@pytest.mark.parametrize(("name", "k", "u_max", "dt", "T"), THESIS)
def test_named_configuration_matches_the_thesis(name, k, u_max, dt, T):
    s = get_system(name)
    assert isinstance(s, System)
    assert s.name == name
    assert (s.config.k, s.u_max, s.dt, s.config.duration) == (k, u_max, dt, T)
    assert s.horizon == round(T / dt)
    assert s.config.substeps >= 1


def test_physical_defaults_of_both_families():
    p = get_system("pendulum-spring/k100").config
    assert (p.m, p.l, p.b, p.g, p.delta) == (1.0, 1.0, 0.01, 9.82, 0.3)
    c = get_system("cartpole-band/k25").config
    assert (c.m_cart, c.m_pole, c.l, c.b, c.g) == (0.5, 0.5, 0.5, 0.1, 9.82)
    for cfg in (p, c):
        assert cfg.init_std == 0.1 and cfg.noise_std == 0.01
        assert np.all(np.asarray(cfg.init_mean) == 0.0)


def test_aliases_pick_the_first_thesis_configuration():
    assert get_system("pendulum-spring").config == get_system("pendulum-spring/k100").config
    assert get_system("cartpole-band").config == get_system("cartpole-band/k25").config


def test_shapes_names_and_angles():
    p, c = get_system("pendulum"), get_system("cartpole")
    assert (p.state_dim, p.control_dim, p.angle_indices) == (2, 1, (1,))
    assert (c.state_dim, c.control_dim, c.angle_indices) == (4, 1, (3,))
    assert len(p.state_names) == 2 and len(c.state_names) == 4
    assert p.state_names[1].startswith("phi") and c.state_names[3].startswith("theta")


def test_initial_distribution_is_diagonal_with_per_coordinate_std():
    s = get_system("cartpole", init_std=(0.1, 0.2, 0.3, 0.4), init_mean=(1, 2, 3, 4))
    np.testing.assert_array_equal(s.init_mean, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(s.init_cov, np.diag([0.01, 0.04, 0.09, 0.16]))
    scalar = get_system("pendulum")
    np.testing.assert_allclose(scalar.init_cov, 0.01 * np.eye(2))


def test_overrides_replace_fields_and_mark_the_name():
    s = get_system("pendulum-spring/k100", k=150, substeps=20)
    assert s.config.k == 150.0 and isinstance(s.config.k, float)
    assert s.config.substeps == 20
    assert s.u_max == 5.0  # untouched fields stay
    assert s.name != "pendulum-spring/k100" and "k=150" in s.name


def test_configs_are_frozen():
    cfg = get_system("pendulum").config
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.k = 1.0  # type: ignore[misc]


def test_simplified_config_drops_the_stiffness_and_applies_the_model_error():
    for name in system_names():
        s = get_system(name)
        simple = s.simplified_config
        assert simple.k == 0.0
        real_values = {field: getattr(s.config, field) for field, _ in s.model_error}
        assert dataclasses.replace(simple, k=s.config.k, **real_values) == s.config
        for field, wrong in s.model_error:
            assert getattr(simple, field) == wrong != getattr(s.config, field)
    assert get_system("pendulum-mismatch").model_error  # the mismatch suite's are not empty


def test_model_error_is_validated():
    config = get_system("pendulum").config
    with pytest.raises(ConfigError, match="dt"):
        System("x", config, (("dt", 0.2),))  # not a physical parameter
    with pytest.raises(ConfigError, match="mass m"):
        System("x", config, (("m", -1.0),))  # out of its range


def test_overrides_change_the_real_system_and_keep_the_model_error():
    s = get_system("pendulum-mismatch/k100", b=0.3)
    assert s.config.b == 0.3 and s.simplified_config.b == 0.0
    assert s.model_error == get_system("pendulum-mismatch/k100").model_error


def test_unknown_system_lists_every_known_name():
    with pytest.raises(UnknownSystemError) as info:
        get_system("pendulum-spring/k999")
    msg = str(info.value)
    assert "pendulum-spring/k999" in msg
    for name in system_names():
        assert name in msg
    assert isinstance(info.value, ConfigError) and isinstance(info.value, ValueError)


def test_unknown_override_names_the_known_fields():
    with pytest.raises(ConfigError, match=r"stiffnes.*known: .*\bk\b"):
        get_system("pendulum", stiffnes=3.0)


# (system, override, words that the message must contain)
BAD = [
    ("pendulum-spring/k100", {"k": -1.0}, ["stiffness k", ">= 0", "-1.0"]),
    ("cartpole-band/k25", {"k": -0.5}, ["stiffness k", ">= 0"]),
    ("pendulum", {"dt": 0.0}, ["dt", "> 0"]),
    ("cartpole", {"dt": -0.1}, ["dt", "> 0"]),
    ("pendulum", {"duration": 0.05}, ["duration", ">= dt", "one control step"]),
    ("cartpole", {"duration": 0.0}, ["duration", ">= dt"]),
    ("pendulum", {"u_max": 0.0}, ["u_max", "> 0"]),
    ("pendulum", {"m": 0.0}, ["mass m", "> 0"]),
    ("pendulum", {"l": -1.0}, ["length l", "> 0"]),
    ("pendulum", {"b": -0.01}, ["friction b", ">= 0"]),
    ("pendulum", {"g": -9.8}, ["gravity g", ">= 0"]),
    ("pendulum-spring/k100", {"delta": 0.0}, ["delta", "> 0"]),
    ("pendulum-spring/k100", {"delta": math.pi}, ["delta", "< 3.14159"]),
    ("cartpole", {"m_cart": 0.0}, ["m_cart", "> 0"]),
    ("cartpole", {"m_pole": -1.0}, ["m_pole", "> 0"]),
    ("cartpole", {"l": 0.0}, ["pole length l", "> 0"]),
    ("pendulum", {"noise_std": -0.1}, ["noise_std", ">= 0"]),
    ("pendulum", {"init_std": -0.1}, ["init_std", ">= 0"]),
    ("cartpole", {"init_std": (0.1, 0.1, -0.1, 0.1)}, ["init_std", ">= 0"]),
    ("cartpole", {"init_mean": (0.0, 0.0)}, ["init_mean", "4 entries"]),
    ("pendulum", {"substeps": 0}, ["substeps", "integer >= 1"]),
    ("pendulum", {"substeps": 2.5}, ["substeps", "integer >= 1"]),
    ("pendulum", {"substeps": True}, ["substeps", "integer >= 1"]),
    ("pendulum", {"k": float("nan")}, ["stiffness k", "finite"]),
    ("pendulum", {"k": "stiff"}, ["stiffness k", "real number"]),
]


@pytest.mark.parametrize(("name", "override", "words"), BAD)
def test_bad_value_names_the_field_and_its_range(name, override, words):
    with pytest.raises(ConfigError) as info:
        get_system(name, **override)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_config_classes_validate_on_direct_construction_too():
    with pytest.raises(ConfigError, match="stiffness k must be >= 0, got -1.0"):
        PendulumSpringConfig(k=-1.0)
    with pytest.raises(ConfigError, match="control period dt must be > 0"):
        CartPoleBandConfig(dt=0.0)


def test_shortest_allowed_horizon_is_one_step():
    s = get_system("pendulum", duration=0.1)
    assert s.horizon == 1


def test_a_model_error_changes_the_simplified_dynamics_not_the_real_ones():
    wrong = get_system("pendulum-mismatch/k100")
    right = System("same real system, exact parameters", wrong.config)
    x, u = np.array([1.0, 2.0]), np.array([0.5])
    assert not np.allclose(wrong.simplified_step(x, u), right.simplified_step(x, u))
    # the real system is the same: same energy, same rollout from the same seed
    np.testing.assert_array_equal(wrong.energy(x), right.energy(x))
    a = wrong.real_rollout(lambda s: np.zeros(1), seed=3)
    b = right.real_rollout(lambda s: np.zeros(1), seed=3)
    np.testing.assert_array_equal(a.states, b.states)
