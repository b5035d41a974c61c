"""The named configurations of the thesis experiments and PILCO's baselines.

============================  =====  ======  =======  =====
name                          k      u_max   dt (s)   T (s)
============================  =====  ======  =======  =====
``pendulum``                  0      2.5     0.1      4
``pendulum-spring/k100``      100    5       0.1      4
``pendulum-spring/k200``      200    15      0.05     4
``pendulum-spring/k500``      500    25      0.0125   2
``cartpole``                  0      10      0.1      4
``cartpole-band/k25``         25     10      0.1      4
``cartpole-band/k50``         50     15      0.1      4
``cartpole-band/k120``        120    15      0.05     4
``pendulum-mismatch/k100``    100    5       0.1      4
``cartpole-mismatch/k25``     25     10      0.1      4
============================  =====  ======  =======  =====

``pendulum-spring``, ``cartpole-band``, ``pendulum-mismatch`` and
``cartpole-mismatch`` alone mean the first (k100, k25).

The ``*-mismatch`` configurations (the model-mismatch suite) are what
real robots look like: besides the missing spring or band, the simplified
model has wrong masses and lengths and no friction (:data:`MODEL_ERRORS`).
``pendulum-mismatch/k100`` is ``pendulum-spring/k100`` with pivot friction
b = 0.2 N m s (PILCO's is 0.01); its simplified model has m = 1.3 kg (real 1,
+30 %), l = 0.75 m (real 1, -25 %), b = 0. The CMA-ES policy found on that
model succeeded in none of 10 real rollouts (measured, seed 0); a milder
candidate (m -25 %, l +20 %, real b = 0.1) was dropped because its policy
succeeded in 9 of 10. ``cartpole-mismatch/k25`` is ``cartpole-band/k25``
whose simplified model has m_cart = 0.65 kg (real 0.5, +30 %), m_pole =
0.375 kg (real 0.5, -25 %), l = 0.625 m (real 0.5, +25 %), b = 0 (real 0.1
N s/m).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from simpilco.errors import ConfigError, UnknownSystemError
from simpilco.systems.configs import CartPoleBandConfig, Config, PendulumSpringConfig

if TYPE_CHECKING:
    from simpilco.systems.custom import UserSystem
    from simpilco.systems.system import System

__all__ = [
    "ALIASES",
    "DESCRIPTIONS",
    "EXAMPLES",
    "MODEL_ERRORS",
    "NAMED",
    "get_system",
    "system_names",
]

_P, _C = PendulumSpringConfig, CartPoleBandConfig

NAMED: dict[str, Config] = {
    "pendulum": _P(k=0.0, u_max=2.5, dt=0.1, duration=4.0),
    "pendulum-spring/k100": _P(k=100.0, u_max=5.0, dt=0.1, duration=4.0),
    "pendulum-spring/k200": _P(k=200.0, u_max=15.0, dt=0.05, duration=4.0),
    "pendulum-spring/k500": _P(k=500.0, u_max=25.0, dt=0.0125, duration=2.0),
    "cartpole": _C(k=0.0, u_max=10.0, dt=0.1, duration=4.0),
    "cartpole-band/k25": _C(k=25.0, u_max=10.0, dt=0.1, duration=4.0),
    "cartpole-band/k50": _C(k=50.0, u_max=15.0, dt=0.1, duration=4.0),
    "cartpole-band/k120": _C(k=120.0, u_max=15.0, dt=0.05, duration=4.0),
    "pendulum-mismatch/k100": _P(k=100.0, b=0.2, u_max=5.0, dt=0.1, duration=4.0),
    "cartpole-mismatch/k25": _C(k=25.0, u_max=10.0, dt=0.1, duration=4.0),
}
"""Every named configuration (of the real system)."""

MODEL_ERRORS: dict[str, tuple[tuple[str, float], ...]] = {
    "pendulum-mismatch/k100": (("m", 1.3), ("l", 0.75), ("b", 0.0)),
    "cartpole-mismatch/k25": (("m_cart", 0.65), ("m_pole", 0.375), ("l", 0.625), ("b", 0.0)),
}
"""Named configuration -> the parameters its simplified model has wrong
(:attr:`~simpilco.systems.system.System.model_error`); absent: none."""

ALIASES: dict[str, str] = {
    "pendulum-spring": "pendulum-spring/k100",
    "cartpole-band": "cartpole-band/k25",
    "pendulum-mismatch": "pendulum-mismatch/k100",
    "cartpole-mismatch": "cartpole-mismatch/k25",
}
"""Short names and the configuration they stand for."""

DESCRIPTIONS: dict[str, str] = {
    "pendulum": "nothing (k = 0)",
    "pendulum-spring/k100": "the spring",
    "pendulum-spring/k200": "the spring",
    "pendulum-spring/k500": "the spring",
    "cartpole": "nothing (k = 0)",
    "cartpole-band/k25": "the elastic band",
    "cartpole-band/k50": "the elastic band",
    "cartpole-band/k120": "the elastic band",
    "pendulum-mismatch/k100": "the spring, friction; m, l wrong",
    "cartpole-mismatch/k25": "the band, friction; masses, l wrong",
}
"""What the simplified model of each named system leaves out."""

EXAMPLES: dict[str, tuple[str, str]] = {
    "cartpole-rig": (
        "simpilco.systems.examples.cartpole_rig:make_system",
        "Coulomb friction and an actuator delay (a NumPy rig, a frictionless model)",
    ),
    "mountain-car": (
        "simpilco.systems.examples.mountain_car:make_system",
        "the hill's true steepness (Gymnasium's MountainCarContinuous-v0, ending at the goal)",
    ),
}
"""Systems written as a user writes one (:mod:`simpilco.systems.examples`): name ->
(the factory it loads, what its simplified model leaves out)."""


def system_names() -> list[str]:
    """The names accepted by :func:`get_system` (aliases not included)."""
    return list(NAMED)


def get_system(name: str, **overrides) -> System | UserSystem:
    """The named system, with config fields replaced by ``overrides``.

    Example::

        get_system("pendulum-spring/k100", k=150.0, substeps=20)
        get_system("examples/gym_pendulum.py:make_system", mass=1.2)  # factory(**overrides)

    Raises:
        UnknownSystemError: ``name`` is not a named configuration.
        ConfigError: an override names no field or is out of its range.
    """
    # The systems themselves load JAX: imported here, so the tables above do not.
    from simpilco.systems.loader import (
        is_user_spec,
        load_user_system,
        looks_like_a_file,
        missing_factory_error,
    )
    from simpilco.systems.system import System

    if is_user_spec(name):
        return load_user_system(name, **overrides)
    if name in EXAMPLES:
        return load_user_system(EXAMPLES[name][0], **overrides)
    canonical = ALIASES.get(name, name)
    if canonical not in NAMED and looks_like_a_file(name):
        raise missing_factory_error(name)
    if canonical not in NAMED:
        raise UnknownSystemError(name, [*NAMED, *ALIASES, *EXAMPLES])
    base = NAMED[canonical]
    fields = [f.name for f in dataclasses.fields(base)]
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown parameter(s) {', '.join(unknown)} for {canonical}; known: {', '.join(fields)}"
        )
    config = dataclasses.replace(base, **overrides)
    model_error = MODEL_ERRORS.get(canonical, ())
    if overrides:
        canonical += "(" + ", ".join(f"{k}={v!r}" for k, v in sorted(overrides.items())) + ")"
    return System(canonical, config, model_error)
