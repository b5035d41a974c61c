"""Physics of the real systems: energy, forces, equilibria, integration order.

The dynamics are checked against facts that do not come from the code under
test: energy conservation, the power balance dE/dt = u v - b v^2, the
Lagrangian mass-matrix form of the cart-pole, and the convergence rate of
classical RK4.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from simpilco.systems import System, cartpole, get_system, pendulum, system_names


def _true_trajectory(system, x0, controls=None):
    """Noise-free states of the real system from x0 under open-loop controls."""
    s = System(system.name, dataclasses.replace(system.config, noise_std=0.0))
    u = iter(np.zeros((s.horizon, 1)) if controls is None else controls)
    return s.real_rollout(lambda _obs: next(u), seed=0, x0=np.asarray(x0, float)).states


def _energy_drift(name, x0, substeps, **overrides):
    s = get_system(name, b=0.0, substeps=substeps, **overrides)
    e = s.energy(_true_trajectory(s, x0))
    return float(np.max(np.abs(e - e[0])))


# ---- energy -------------------------------------------------------------------

# Spring-free (or contact-free) motions: the right-hand side is smooth, so RK4
# shows its 4th order. Measured energy-drift ratios per halving of h are about
# 2^4.5-2^4.9 here (the leading h^4 term of the energy error is partly
# cancelled, so the pre-asymptotic rate is a little above 4).
SMOOTH = [
    ("pendulum", [3.0, 0.0]),
    ("pendulum-spring/k100", [6.0, 0.0]),  # swings to 1.8 rad, never reaches the spring
    ("cartpole-band/k25", [0.3, 0.0, 4.0, 0.5]),
    ("cartpole-band/k120", [0.2, 0.0, 2.0, 0.3]),
]


@pytest.mark.parametrize(("name", "x0"), SMOOTH)
def test_energy_is_conserved_at_fourth_order_without_friction_and_input(name, x0):
    drifts = [_energy_drift(name, x0, n) for n in (4, 8, 16)]
    orders = np.log2(np.array(drifts[:-1]) / np.array(drifts[1:]))
    assert np.all(orders > 3.5), (drifts, orders)
    assert drifts[-1] < 1e-6


@pytest.mark.parametrize("name", ["pendulum", "pendulum-spring/k100", "cartpole-band/k50"])
def test_state_error_shrinks_at_fourth_order(name):
    s = get_system(name, b=0.0)
    x0 = [4.0, 0.2] if s.state_dim == 2 else [0.1, 0.5, 3.0, 0.4]
    ref = _true_trajectory(get_system(name, substeps=256), x0)
    errs = [
        np.max(np.abs(_true_trajectory(get_system(name, substeps=n), x0) - ref)) for n in (4, 8, 16)
    ]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.6) & (orders < 4.4)), (errs, orders)


@pytest.mark.parametrize("name", ["pendulum-spring/k100", "pendulum-spring/k500"])
def test_energy_is_conserved_through_spring_contact(name):
    # Starting inside the contact region, the pendulum is thrown off the spring,
    # swings through the bottom and comes back into contact. The spring force is
    # continuous but its slope jumps at first contact, which costs RK4 its 4th
    # order (measured: erratic rates between 2^0.5 and 2^3.5 per halving), so
    # this test only asks for conservation and an overall shrinking drift.
    x0 = [0.0, np.pi - 0.25]
    s = get_system(name, b=0.0)
    states = _true_trajectory(s, x0)
    assert np.any(pendulum.spring_compression(states[:, 1], s.physics.params(s.config)) > 0)
    assert np.any(-np.cos(states[:, 1]) < np.cos(s.config.delta))  # and out of contact
    scale = 0.5 * s.config.m * s.config.g * s.config.l
    coarse, default, fine = (_energy_drift(name, x0, n) for n in (2, 10, 40))
    assert default < 1e-5 * scale
    assert fine < coarse / 20


POWER_CASES = [(name, seed) for name in system_names() for seed in range(3)]


@pytest.mark.parametrize(("name", "seed"), POWER_CASES)
def test_power_balance_energy_rate_is_input_minus_friction_power(name, seed):
    s = get_system(name)
    p = s.physics.params(s.config)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        x = rng.normal(size=s.state_dim) * 2.0
        x[s.angle_indices[0]] = rng.uniform(-np.pi, np.pi)
        if s.state_dim == 2 and rng.random() < 0.5:  # half the pendulum states in contact
            x[1] = np.pi + rng.uniform(-0.25, 0.25)
        u = jnp.array([rng.uniform(-s.u_max, s.u_max)])
        grad_e = jax.grad(lambda z: s.physics.energy(z, p))(jnp.asarray(x))
        dE = float(grad_e @ s.physics.derivative(jnp.asarray(x), u, p))
        v = x[0] if s.state_dim == 2 else x[1]  # pivot or cart velocity
        expected = float(u[0]) * v - s.config.b * v**2
        assert dE == pytest.approx(expected, rel=1e-9, abs=1e-9)


# ---- spring and band ----------------------------------------------------------


def test_spring_is_silent_outside_contact_and_pushes_down_inside():
    s = get_system("pendulum-spring/k100")
    p = s.physics.params(s.config)
    delta = s.config.delta
    phi = np.linspace(-2 * np.pi, 2 * np.pi, 4001)
    psi = np.abs(np.angle(np.exp(1j * (phi - np.pi))))  # angle from upright
    force = np.asarray(pendulum.spring_force(phi, p))
    torque = np.asarray(pendulum.spring_torque(phi, p))
    outside, inside = psi > delta + 1e-9, psi < delta - 1e-9
    assert np.all(force[outside] == 0.0) and np.all(torque[outside] == 0.0)
    assert np.all(force[inside] < 0.0)  # straight down on the tip
    expected = -100.0 * s.config.l * (np.cos(psi[inside]) - np.cos(delta))
    np.testing.assert_allclose(force[inside], expected, rtol=1e-12)
    # Away from upright in the falling direction: the torque opposes sin(phi)'s side.
    off_top = inside & (psi > 1e-6)
    assert np.all(torque[off_top] * np.sin(phi[off_top]) < 0.0)


def test_spring_torque_is_minus_the_slope_of_its_potential():
    p = get_system("pendulum-spring/k200").physics.params(get_system("pendulum-spring/k200").config)

    def potential(phi):
        return 0.5 * p.k * pendulum.spring_compression(phi, p) ** 2

    for phi in np.linspace(np.pi - 0.29, np.pi + 0.29, 13):
        slope = jax.grad(potential)(phi)
        assert float(pendulum.spring_torque(phi, p)) == pytest.approx(-float(slope), rel=1e-12)


def test_spring_acts_like_an_extra_torque_on_the_simplified_pendulum():
    s = get_system("pendulum-spring/k500")
    real, simple = s.physics.params(s.config), s.physics.params(s.simplified_config)
    rng = np.random.default_rng(0)
    for phi in np.concatenate([rng.uniform(-np.pi, np.pi, 20), np.pi + rng.uniform(-0.3, 0.3, 20)]):
        x = jnp.array([rng.normal(), phi])
        u = rng.uniform(-25, 25)
        tau = pendulum.spring_torque(phi, real)
        np.testing.assert_allclose(
            pendulum.derivative(x, jnp.array([u]), real),
            pendulum.derivative(x, jnp.array([u + tau]), simple),
            rtol=1e-12,
            atol=1e-12,
        )


def test_band_force_is_minus_k_x_on_the_cart():
    s = get_system("cartpole-band/k50")
    real, simple = s.physics.params(s.config), s.physics.params(s.simplified_config)
    rng = np.random.default_rng(1)
    for _ in range(30):
        x = jnp.asarray(rng.normal(size=4))
        u = rng.uniform(-15, 15)
        assert float(cartpole.band_force(x[0], real)) == pytest.approx(-50.0 * float(x[0]))
        np.testing.assert_allclose(
            cartpole.derivative(x, jnp.array([u]), real),
            cartpole.derivative(x, jnp.array([u - 50.0 * float(x[0])]), simple),
            rtol=1e-12,
            atol=1e-12,
        )


def test_cartpole_matches_the_lagrangian_mass_matrix_form():
    # M(q) q'' = rhs from L = T - V with q = (x, theta), written out independently.
    s = get_system("cartpole-band/k120")
    p = s.physics.params(s.config)
    M, m, l, b, g, k = p.m_cart, p.m_pole, p.l, p.b, p.g, p.k
    rng = np.random.default_rng(2)
    for _ in range(30):
        xc, dxc, dth, th = rng.normal(size=4) * [1, 2, 3, 2]
        u = rng.uniform(-15, 15)
        mass = np.array(
            [[M + m, 0.5 * m * l * np.cos(th)], [0.5 * m * l * np.cos(th), m * l**2 / 3]]
        )
        rhs = np.array(
            [
                u - b * dxc - k * xc + 0.5 * m * l * dth**2 * np.sin(th),
                -0.5 * m * g * l * np.sin(th),
            ]
        )
        ddx, ddth = np.linalg.solve(mass, rhs)
        f = np.asarray(cartpole.derivative(jnp.array([xc, dxc, dth, th]), jnp.array([u]), p))
        np.testing.assert_allclose(f, [dxc, ddx, ddth, dth], rtol=1e-10, atol=1e-10)


def test_positive_force_makes_the_pole_lag():
    s = get_system("cartpole")
    p = s.physics.params(s.config)
    f = np.asarray(cartpole.derivative(jnp.zeros(4), jnp.array([5.0]), p))
    assert f[1] > 0 and f[2] < 0  # cart forward, pole swings back
    tip_acc_x = f[1] + s.config.l * f[2]  # d^2/dt^2 (x + l sin theta) at rest, theta = 0
    assert tip_acc_x < f[1]
    # The tip formula of the cost sees the same lag after one control period.
    x1 = s.simplified_step(jnp.zeros(4), 5.0)
    tip = s.tip(np.asarray(x1)[None])[0]
    assert tip[0] < float(x1[0])


# ---- equilibria -------------------------------------------------------------------


@pytest.mark.parametrize("name", system_names())
def test_hanging_down_at_rest_is_an_equilibrium(name):
    s = get_system(name)
    p = s.physics.params(s.config)
    x = jnp.zeros(s.state_dim)
    np.testing.assert_array_equal(s.physics.derivative(x, jnp.zeros(1), p), np.zeros(s.state_dim))
    np.testing.assert_array_equal(_true_trajectory(s, np.zeros(s.state_dim))[-1], 0.0)


@pytest.mark.parametrize(
    "name",
    ["pendulum-spring/k100", "pendulum-spring/k500", "cartpole-band/k25", "cartpole-band/k120"],
)
def test_the_inverted_position_is_an_equilibrium(name):
    s = get_system(name)
    p = s.physics.params(s.config)
    up = np.zeros(s.state_dim)
    up[s.angle_indices[0]] = np.pi
    if s.state_dim == 2:  # the spring is compressed there, yet exerts no torque
        assert float(pendulum.spring_compression(np.pi, p)) > 0.0
    f = np.asarray(s.physics.derivative(jnp.asarray(up), jnp.zeros(1), p))
    assert np.max(np.abs(f)) < 1e-12
    x1 = np.asarray(s.real.step(up, np.zeros(1)))
    assert np.max(np.abs(x1 - up)) < 1e-12


def test_a_stiffer_spring_makes_the_inverted_position_less_stable():
    rates = []
    for name in (
        "pendulum",
        "pendulum-spring/k100",
        "pendulum-spring/k200",
        "pendulum-spring/k500",
    ):
        s = get_system(name)
        p = s.physics.params(s.config)
        jac = jax.jacfwd(lambda x, p=p, s=s: s.physics.derivative(x, jnp.zeros(1), p))(
            jnp.array([0.0, np.pi])
        )
        rates.append(float(np.max(np.linalg.eigvals(np.asarray(jac)).real)))
    assert rates[0] > 0  # upright is unstable already without the spring
    assert all(a < b for a, b in zip(rates, rates[1:], strict=False))


# ---- real versus simplified -----------------------------------------------------


@pytest.mark.parametrize("name", ["pendulum", "cartpole"])
def test_with_k_zero_real_and_simplified_agree(name):
    s = get_system(name)
    # Same equations and parameters ...
    assert s.physics.params(s.config) == s.physics.params(s.simplified_config)
    rng = np.random.default_rng(3)
    x0 = s.sample_initial_state(rng)
    controls = rng.uniform(-s.u_max, s.u_max, size=(s.horizon, 1))
    real = _true_trajectory(s, x0, controls)
    simple = np.asarray(s.simplified_trajectory(x0, controls))
    # ... so the trajectories agree to round-off: the real step and the scanned
    # simplified step are separately compiled XLA programs, which may round the
    # last bit differently (observed: <= 1e-15).
    np.testing.assert_allclose(real, simple, rtol=0, atol=1e-12)


def test_with_a_spring_real_and_simplified_differ_only_after_contact():
    s = get_system("pendulum-spring/k100", b=0.0)
    x0 = np.array([7.6, 0.0])  # at the bottom, with the energy to swing into contact
    real, simple = (
        _true_trajectory(s, x0),
        np.asarray(s.simplified_trajectory(x0, np.zeros((40, 1)))),
    )
    contact = -np.cos(real[:, 1]) > np.cos(s.config.delta)
    first = int(np.argmax(contact))
    assert first > 0
    np.testing.assert_allclose(real[:first], simple[:first], atol=1e-12)
    assert np.max(np.abs(real - simple)) > 1e-2


# ---- tip, cost ---------------------------------------------------------------------


def test_tip_and_cost_follow_the_geometry():
    p, c = get_system("pendulum"), get_system("cartpole")
    rng = np.random.default_rng(4)
    xp = rng.normal(size=(50, 2)) * 3
    np.testing.assert_allclose(p.tip(xp), np.c_[np.sin(xp[:, 1]), -np.cos(xp[:, 1])], atol=1e-14)
    xc = rng.normal(size=(50, 4)) * 2
    np.testing.assert_allclose(
        c.tip(xc), np.c_[xc[:, 0] + 0.5 * np.sin(xc[:, 3]), -0.5 * np.cos(xc[:, 3])], atol=1e-14
    )
    for s, x, w in ((p, xp, 0.5), (c, xc, 0.25)):
        d2 = np.sum((s.tip(x) - [0.0, s.config.l]) ** 2, axis=1)
        np.testing.assert_allclose(s.cost_of(x), 1 - np.exp(-d2 / (2 * w**2)), atol=1e-14)
        assert s.cost.width == w
        assert s.cost.tip_matrix.shape == (2, s.state_dim + 2 * len(s.angle_indices))
    assert p.cost_of(np.array([[0.0, np.pi]]))[0] == pytest.approx(0.0, abs=1e-15)
    assert c.cost_of(np.array([[0.0, 0.0, 0.0, -np.pi]]))[0] == pytest.approx(0.0, abs=1e-15)
    assert p.cost_of(np.zeros((1, 2)))[0] == pytest.approx(1 - np.exp(-4 / 0.5))
