"""Where the GP lives: the real state (PILCO) or the difference from a reference (thesis).

Both learners share one formula. With a reference trajectory
``(x^A_t, u^A_t)`` the GP is trained on the difference data (thesis eq. 3.4,
sec. 3.1)

.. math::  s_t = x^R_t - x^A_t, \\quad u^D_t = u^R_t - u^A_t, \\quad
           \\text{inputs } (s_t, u^D_t), \\ \\text{targets } s_{t+1} - s_t,

and propagation starts from ``s_0 ~ N(mu_0 - x^A_0, Sigma_0)``. Standard
PILCO is the zero reference: the GP then models the real state itself.

With ``reference_inputs`` (beyond the thesis) the inputs also hold the
reference state ``x^A_t``: the thesis' inputs cannot tell two moments of
the reference apart, although the real system's difference from it (for
a band pulling with ``-k x``: the force at ``x^A_t + s_t``) depends on it.

With ``rebase_reference`` (beyond the thesis, :class:`RebasedFrame`) the
reference is not the first policy's: each real rollout is paired with the
simplified-model rollout of the policy that made it, and a policy is
evaluated on its own simplified rollout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from simpilco.engine import (
    Gaussian,
    GPDynamics,
    RebasedGPDynamics,
    Reference,
    dynamics_features,
    zero_reference,
)

__all__ = ["ModelFrame", "RebasedFrame", "difference_data"]


def difference_data(
    trajectories: Sequence[tuple[np.ndarray, np.ndarray]],
    references: Sequence[Reference],
    angles: Sequence[int],
    reference_inputs: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """GP inputs ``(s_t, u^D_t[, x^A_t])`` and targets ``s_{t+1} - s_t`` (module docstring)
    of each ``(states (H+1, D), controls (H, F))`` pair against its own reference."""
    inputs, targets = [], []
    for (states, controls), reference in zip(trajectories, references, strict=True):
        ref_x = np.asarray(reference.states)
        s = states - ref_x
        u = controls - np.asarray(reference.controls)
        seen = ref_x[:-1] if reference_inputs else None
        inputs.append(np.asarray(dynamics_features(s[:-1], u, tuple(angles), seen)))
        targets.append(s[1:] - s[:-1])
    return np.concatenate(inputs), np.concatenate(targets)


@dataclass(frozen=True)
class ModelFrame:
    """A reference trajectory and the matching initial distribution of ``s_0``."""

    reference: Reference
    init: Gaussian
    reference_inputs: bool = False

    @classmethod
    def real_state(cls, horizon: int, init_mean, init_cov, control_dim: int) -> ModelFrame:
        """Standard PILCO: zero reference, ``s_0 = x_0``."""
        mean = jnp.asarray(init_mean, dtype=float)
        ref = zero_reference(horizon, mean.shape[0], control_dim)
        return cls(ref, Gaussian(mean, jnp.asarray(init_cov, dtype=float)))

    @classmethod
    def difference(
        cls, ref_states, ref_controls, init_mean, init_cov, reference_inputs: bool = False
    ) -> ModelFrame:
        """The thesis method: differences from the simplified model's trajectory."""
        ref = Reference(
            jnp.asarray(ref_states, dtype=float), jnp.asarray(ref_controls, dtype=float)
        )
        mean = jnp.asarray(init_mean, dtype=float) - ref.states[0]
        return cls(ref, Gaussian(mean, jnp.asarray(init_cov, dtype=float)), reference_inputs)

    def training_data(
        self, trajectories: Sequence[tuple[np.ndarray, np.ndarray]], angles: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """GP inputs and targets from ``(states (H+1, D), controls (H, F))`` pairs."""
        return difference_data(
            trajectories, [self.reference] * len(trajectories), angles, self.reference_inputs
        )

    def dynamics(self, gp, angles: Sequence[int]) -> GPDynamics:
        """The engine's model of this frame with the trained GP ``gp`` (propagated from
        :attr:`init` by :func:`~simpilco.engine.evaluate_policy`)."""
        return GPDynamics(gp, self.reference, tuple(angles), self.reference_inputs)


@dataclass(frozen=True)
class RebasedFrame:
    """The difference model with the reference of the policy evaluated
    (:class:`~simpilco.engine.RebasedGPDynamics`).

    Attributes:
        references: the reference of each training trajectory: the simplified rollout,
            from the initial-state mean, of the policy that made it.
        simplified: the simplified model ``f(x, u)`` as a pytree.
        start: ``(D,)`` the initial-state mean, every reference's first state.
        init: ``N(0, Sigma_0)``, the distribution of ``s_0 = x^R_0 - x^A_0``.
        reference_inputs: the GP's inputs end with the reference state's features.
    """

    references: tuple[Reference, ...]
    simplified: object
    start: jnp.ndarray
    init: Gaussian
    reference_inputs: bool = False

    def training_data(
        self, trajectories: Sequence[tuple[np.ndarray, np.ndarray]], angles: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """GP inputs and targets, each pair against the reference of its own policy."""
        return difference_data(trajectories, self.references, angles, self.reference_inputs)

    def dynamics(self, gp, angles: Sequence[int]) -> RebasedGPDynamics:
        """The engine's model with the trained GP ``gp``, re-based on each policy evaluated."""
        horizon = self.references[0].controls.shape[0]
        return RebasedGPDynamics(
            gp, self.simplified, self.start, horizon, tuple(angles), self.reference_inputs
        )
