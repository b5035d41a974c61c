"""Physics of the thesis' systems: real versions (rollouts only) and simplified models.

Named configurations (see :mod:`simpilco.systems.registry`)::

    from simpilco.systems import get_system
    system = get_system("pendulum-spring/k100")
    rollout = system.real_rollout(lambda x: 0.0, seed=0)     # the real system
    x1 = system.simplified_step(rollout.states[0], 1.0)       # the simplified model

Your own system: :class:`UserSystem` (:mod:`simpilco.systems.custom`), and any
Gymnasium environment as its real system (:mod:`simpilco.systems.gym_adapter`).

Both are assembled from a :class:`Task`, a :class:`SimplifiedModel` and a
:class:`RealSystem` and answer :class:`LearningSystem`, the interface the
learners read (:mod:`simpilco.systems.protocols`).

Importing this package also registers the Gymnasium environments
``simpilco/Pendulum-v0``, ``simpilco/PendulumSpring-v0``, ``simpilco/CartPole-v0``
and ``simpilco/CartPoleBand-v0`` (see :mod:`simpilco.systems.gym_envs`).

The names below load on first use (PEP 562), so importing the package, its
configurations (:mod:`~simpilco.systems.configs`) or its registry loads no
JAX; every module that computes with JAX switches it to float64 first
(:mod:`simpilco._x64`).
"""

from simpilco._lazy import lazy_names
from simpilco.systems.gym_ids import register_envs as _register_envs

_HOMES = {
    "CalibratableSystem": "protocols",
    "CartPoleBandConfig": "configs",
    "CostSpec": "spec",
    "LearningSystem": "protocols",
    "PendulumSpringConfig": "configs",
    "RealSystem": "protocols",
    "Rollout": "rollout",
    "RolloutError": "user_rollout",
    "SimplifiedModel": "protocols",
    "SuccessSpec": "spec",
    "System": "system",
    "Task": "task",
    "UserSystem": "custom",
    "get_system": "registry",
    "system_names": "registry",
}
"""Each public name and the module of this package that defines it."""

__all__ = sorted(_HOMES)
__getattr__, __dir__ = lazy_names(__name__, _HOMES, globals())

_register_envs()
