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
"""

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.systems.cartpole import CartPoleBandConfig
from simpilco.systems.custom import UserSystem
from simpilco.systems.pendulum import PendulumSpringConfig
from simpilco.systems.protocols import LearningSystem, RealSystem, SimplifiedModel
from simpilco.systems.registry import get_system, system_names
from simpilco.systems.rollout import Rollout
from simpilco.systems.spec import CostSpec, SuccessSpec
from simpilco.systems.system import System
from simpilco.systems.task import Task
from simpilco.systems.user_rollout import RolloutError

__all__ = [
    "CartPoleBandConfig",
    "CostSpec",
    "LearningSystem",
    "PendulumSpringConfig",
    "RealSystem",
    "Rollout",
    "RolloutError",
    "SimplifiedModel",
    "SuccessSpec",
    "System",
    "Task",
    "UserSystem",
    "get_system",
    "system_names",
]

from simpilco.systems.gym_envs import register_envs as _register_envs  # noqa: E402

_register_envs()
