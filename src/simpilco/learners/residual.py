"""The ``residual`` learner's model: the simplified model plus a GP on its one-step errors.

The dynamics model is ``x_{t+1} = f(x_t, u_t) + g(x_t, u_t)`` with ``f`` the
system's :meth:`~simpilco.systems.System.simplified_step` and ``g`` the GP,
trained on every real transition (README, "Learners"):

.. math::  \\text{inputs } \\phi(x_t, u_t) = \\text{dynamics\\_features}(x_t, u_t),
           \\qquad \\text{targets } r_t = x_{t+1} - f(x_t, u_t).

Unlike the ``difference`` learner's GP, ``g`` is a function of the absolute
state and control, so the correction is not tied to one reference
trajectory. The policy is evaluated by
:func:`~simpilco.engine.residual.expected_return_residual_grad_and_prediction`
(``f`` linearised about the mean, or an unscented transform). The first
policy is the ``difference`` learner's CMA-ES policy on the simplified
model; afterwards the loop is ``pilco``'s.

:class:`ResidualFrame` is a :class:`~simpilco.learners.learner_model.LearnerModel`,
as :class:`~simpilco.learners.frame.ModelFrame` is.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from simpilco.engine import Gaussian, dynamics_features
from simpilco.engine.gp import GPPosterior, predict
from simpilco.engine.residual import ResidualDynamics, simplified_model

__all__ = ["ResidualFrame", "batched_step", "with_gp_mean"]


@jax.jit
def batched_step(model, states, controls):
    """``f`` (a :func:`~simpilco.engine.residual.simplified_model`) over ``(N, D), (N, F)``."""
    return jax.vmap(model)(states, controls)


@dataclass(frozen=True)
class _PlusGPMean:
    """``(f, gp, x, u) -> f(x, u) + m_g(phi(x, u))``: static, equal for equal ``angles``."""

    angles: tuple[int, ...]

    def __call__(self, model, gp, x, u):
        u = jnp.reshape(u, (-1,))
        mean, _ = predict(gp, dynamics_features(x[None], u[None], self.angles))
        return model(x, u) + mean[0]


def with_gp_mean(model, gp: GPPosterior, angles: Sequence[int]) -> jax.tree_util.Partial:
    """The deterministic one-step model ``x_{t+1} = f(x_t, u_t) + m_g(x_t, u_t)``, ``m_g`` the
    GP's posterior mean (eq. 3.11), as a :func:`~simpilco.engine.residual.simplified_model`
    pytree whose GP is traced: sampled rollouts of the residual model without its variance."""
    return jax.tree_util.Partial(_PlusGPMean(tuple(angles)), simplified_model(model), gp)


@dataclass(frozen=True)
class ResidualFrame:
    """The residual model of a system: its simplified step, horizon and ``x_0 ~ N(mu_0, S_0)``.

    Attributes:
        simplified_step: the simplified model ``f(x (D,), u (F,))``: pure JAX, a hashable
            function or a :class:`jax.tree_util.Partial` whose arrays are traced.
        horizon: steps ``H`` of a rollout.
        init: the initial-state distribution.
        method: how ``f`` is moment-matched: ``"linearise"`` or ``"unscented"``.
        observation_noise: ``(D,)`` noise variance of the state the policy acts on in the
            prediction, or ``None`` (it acts on the latent state).
    """

    simplified_step: Callable[[jax.Array, jax.Array], jax.Array]
    horizon: int
    init: Gaussian
    method: str = "linearise"
    observation_noise: np.ndarray | None = None

    @classmethod
    def for_system(cls, system, method: str = "linearise") -> ResidualFrame:
        """The frame of a :class:`~simpilco.systems.System` (or any object with the same API)."""
        init = Gaussian(
            jnp.asarray(system.init_mean, dtype=float), jnp.asarray(system.init_cov, dtype=float)
        )
        return cls(system.simplified_step, int(system.horizon), init, method)

    def training_data(
        self, trajectories: Sequence[tuple[np.ndarray, np.ndarray]], angles: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """GP inputs ``phi(x_t, u_t)`` and residual targets ``x_{t+1} - f(x_t, u_t)``.

        Args:
            trajectories: ``(states (H+1, D), controls (H, F))`` pairs of real rollouts.
            angles: indices of the state's angle coordinates.
        """
        model = simplified_model(self.simplified_step)
        inputs, targets = [], []
        for states, controls in trajectories:
            states = np.asarray(states, dtype=float)
            controls = np.asarray(controls, dtype=float)
            predicted = np.asarray(
                batched_step(model, jnp.asarray(states[:-1]), jnp.asarray(controls))
            )
            inputs.append(np.asarray(dynamics_features(states[:-1], controls, tuple(angles))))
            targets.append(states[1:] - predicted)
        return np.concatenate(inputs), np.concatenate(targets)

    def dynamics(self, gp, angles: Sequence[int]) -> ResidualDynamics:
        """The engine's residual model with GP ``gp`` (``None``: the simplified model alone),
        propagated from :attr:`init` by :func:`~simpilco.engine.evaluate_policy`."""
        noise = None if self.observation_noise is None else jnp.asarray(self.observation_noise)
        return ResidualDynamics(
            self.simplified_step, gp, self.horizon, tuple(angles), self.method, noise
        )
