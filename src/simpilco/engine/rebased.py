"""The difference model with its reference re-based on the policy being evaluated.

The thesis' difference model (:class:`~simpilco.engine.propagation.GPDynamics`)
propagates the offset ``s_t = x^R_t - x^A_t`` from one fixed reference, the
simplified-model trajectory of the first policy. Here the reference is the
deterministic simplified-model rollout of the policy ``pi_theta`` itself,
from the initial-state mean ``mu_0``:

.. math::  x^A_0(\\theta) = \\mu_0, \\quad u^A_t(\\theta) = \\pi_\\theta(x^A_t), \\quad
           x^A_{t+1}(\\theta) = f(x^A_t, u^A_t),

so ``s_0 ~ N(0, Sigma_0)`` and every step of the moment matching is the
difference model's on that reference. ``J(theta)`` then depends on ``theta``
through both the GP propagation and the reference, and reverse-mode autodiff
differentiates through both. Each real rollout is paired with the reference of
the policy that made it when the GP's training data is formed, so the GP learns
how the real system departs from the simplified model under the policy in
charge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from simpilco.engine.cost import SaturatingCost
from simpilco.engine.gaussian import Gaussian
from simpilco.engine.kernel import GPPosterior
from simpilco.engine.policies import Policy
from simpilco.engine.propagation import GPDynamics, Prediction, Reference

__all__ = ["RebasedGPDynamics", "deterministic_rollout", "policy_reference"]


def deterministic_rollout(model, policy: Policy, params: Any, x0, horizon: int):
    """States ``(H+1, D)`` and controls ``(H, F)`` of ``x_{t+1} = model(x_t, pi(x_t))``
    from ``x0``: the closed-loop rollout of the one-step map ``model`` under ``policy``."""
    prepared = policy.prepare(params)  # the state-independent part, once per rollout

    def body(x, _):
        u = policy.control_prepared(prepared, x)
        nxt = model(x, u)
        return nxt, (nxt, u)

    _, (xs, us) = jax.lax.scan(body, x0, None, length=horizon)
    return jnp.concatenate([x0[None], xs]), us


def policy_reference(simplified, policy: Policy, params: Any, start, horizon: int) -> Reference:
    """``(x^A(theta), u^A(theta))``: the closed-loop rollout of ``simplified`` under the
    policy with parameters ``params`` from ``start`` (module docstring)."""
    return Reference(*deterministic_rollout(simplified, policy, params, start, horizon))


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class RebasedGPDynamics:
    """The difference GP on the reference of the policy being evaluated (module docstring).

    Attributes:
        gp: the difference GP (inputs as for :class:`GPDynamics`).
        simplified: the simplified model ``f(x, u)`` as a pytree
            (:func:`~simpilco.engine.residual.simplified_model`); its bound arrays are
            traced.
        start: ``(D,)`` the reference's first state ``x^A_0`` (the initial-state mean).
        horizon: the number of steps ``H``.
        angles: indices of the state's angle coordinates.
        reference_inputs: the GP's inputs end with the reference state's features.
    """

    gp: GPPosterior
    simplified: Any
    start: jnp.ndarray
    horizon: int
    angles: tuple[int, ...]
    reference_inputs: bool = False

    def __post_init__(self):
        object.__setattr__(self, "angles", tuple(self.angles))

    def reference(self, policy: Policy, params: Any) -> Reference:
        """:func:`policy_reference` of ``params`` on this model's simplified model."""
        return policy_reference(self.simplified, policy, params, self.start, self.horizon)

    def propagate(
        self, policy: Policy, params: Any, cost: SaturatingCost, init: Gaussian
    ) -> Prediction:
        """The difference model's prediction on :meth:`reference` of ``params``; ``init``
        is the distribution of ``s_0 = x^R_0 - x^A_0``."""
        model = GPDynamics(
            self.gp, self.reference(policy, params), self.angles, self.reference_inputs
        )
        return model.propagate(policy, params, cost, init)

    def tree_flatten(self):
        return (self.gp, self.simplified, self.start), (
            self.horizon,
            self.angles,
            self.reference_inputs,
        )

    @classmethod
    def tree_unflatten(cls, static, traced) -> RebasedGPDynamics:
        return cls(*traced, *static)
