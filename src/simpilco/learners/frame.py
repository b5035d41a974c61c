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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from simpilco.engine import (
    Gaussian,
    GPDynamics,
    Reference,
    dynamics_features,
    zero_reference,
)

__all__ = ["ModelFrame"]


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
        ref_x = np.asarray(self.reference.states)
        ref_u = np.asarray(self.reference.controls)
        inputs, targets = [], []
        for states, controls in trajectories:
            s = states - ref_x
            u = controls - ref_u
            seen = ref_x[:-1] if self.reference_inputs else None
            inputs.append(np.asarray(dynamics_features(s[:-1], u, tuple(angles), seen)))
            targets.append(s[1:] - s[:-1])
        return np.concatenate(inputs), np.concatenate(targets)

    def dynamics(self, gp, angles: Sequence[int]) -> GPDynamics:
        """The engine's model of this frame with the trained GP ``gp`` (propagated from
        :attr:`init` by :func:`~simpilco.engine.evaluate_policy`)."""
        return GPDynamics(gp, self.reference, tuple(angles), self.reference_inputs)
