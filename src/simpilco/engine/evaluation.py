"""A policy on a dynamics model: the expected long-term cost, its gradient and the prediction.

Policy search minimises the expected long-term cost of the policy
``u_t = pi_theta(x_t)`` from ``x_0 ~ N(mu_0, Sigma_0)`` over ``H`` steps
(Deisenroth & Rasmussen 2011, eq. 1; thesis eq. 3.1)

.. math::  J(\\theta) = \\sum_{t=1}^{H} \\mathbb{E}_{x_t}[c(x_t)],

the constant ``t = 0`` term dropped. Every ``p(x_t)`` is approximated by a
Gaussian and propagated by moment matching: from ``x_t ~ N(m_t, S_t)`` the
policy's moments give the joint Gaussian of ``(x_t, u_t)`` (with
``Cov[x_t, u_t] = S_t V_u``), the dynamics model maps it to
``N(m_{t+1}, S_{t+1})``, and ``E[c(x_{t+1})]`` of the saturating cost is
exact for that Gaussian. The models (:class:`DynamicsModel`):

* :class:`~simpilco.engine.propagation.GPDynamics`: a GP on the offset
  ``s_t = x^R_t - x^A_t`` of the real state from a deterministic reference
  ``(x^A_t, u^A_t)`` (thesis eq. 3.4), its input ``[s_t, u^R_t - u^A_t]``,
  its output ``Delta s``, so ``m_{t+1} = m_t + mu_Delta`` and
  ``S_{t+1} = S_t + Sigma_Delta + Cov[s, Delta] + Cov[s, Delta]^T``; the
  predicted real state is ``x^R_t ~ N(x^A_t + m_t, S_t)`` (eq. 3.5-3.13).
  The zero reference is PILCO.
* :class:`~simpilco.engine.residual.ResidualDynamics`: ``x_{t+1} = f(x_t, u_t)
  + g(x_t, u_t)``, a simplified model ``f`` (linearised or unscented) plus a
  GP ``g`` on its residuals (or ``f`` alone).

``dJ/dtheta`` is reverse-mode autodiff through the whole recursion (the
chain rule of eq. 3.15-3.20, which PILCO writes out by hand).
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp

from simpilco.engine.cost import SaturatingCost
from simpilco.engine.gaussian import Gaussian
from simpilco.engine.policies import Policy
from simpilco.engine.propagation import Prediction

__all__ = ["DynamicsModel", "PolicyEvaluation", "evaluate_policy"]


class DynamicsModel(Protocol):
    """A dynamics model :func:`evaluate_policy` propagates a policy through.

    A pytree: its arrays are traced, its static parts (its tree structure,
    the record's type included) pick the compiled program.
    """

    def propagate(
        self, policy: Policy, params: Any, cost: SaturatingCost, init: Gaussian
    ) -> Prediction:
        """:class:`~simpilco.engine.propagation.Prediction` of the real state over the
        horizon, from ``init`` (``t = 0``) under the policy with parameters ``params``."""
        ...


class PolicyEvaluation(NamedTuple):
    """What :func:`evaluate_policy` returns.

    Attributes:
        J: the expected long-term cost ``sum_{t=1}^H E[c(x_t)]`` (a scalar).
        grad: ``dJ/dtheta``, a pytree like the policy's parameters; ``None``
            when it was not asked for.
        prediction: the :class:`~simpilco.engine.propagation.Prediction` of the
            real state (means, covariances, expected costs, control moments).
    """

    J: jnp.ndarray
    grad: Any | None
    prediction: Prediction


def _expected_long_term_cost(params, policy, model, cost, init):
    prediction = model.propagate(policy, params, cost, init)
    return prediction.costs[1:].sum(), prediction


@partial(jax.jit, static_argnames=("policy", "gradient"))
def evaluate_policy(
    policy: Policy,
    params: Any,
    model: DynamicsModel,
    cost: SaturatingCost,
    init: Gaussian,
    *,
    gradient: bool = True,
) -> PolicyEvaluation:
    """``J(theta)``, ``dJ/dtheta`` and the prediction of ``policy`` on ``model`` (module docstring).

    One compiled program per policy, model type and static parts of the
    model, and ``gradient``: new arrays (a refitted GP, a simplified model's
    new traced parameters, new policy parameters) reuse it.

    Args:
        policy: a static policy description (hashable:
            :class:`~simpilco.engine.policies.RBFPolicy`,
            :class:`~simpilco.engine.policies.LinearPolicy`).
        params: its parameters ``theta`` (a pytree).
        model: :class:`~simpilco.engine.propagation.GPDynamics` or
            :class:`~simpilco.engine.residual.ResidualDynamics`.
        cost: the saturating cost of the real state.
        init: the Gaussian the model starts from: over ``x_0`` (PILCO, the
            residual model), over ``x^R_0 - x^A_0`` (the difference model).
        gradient: also compute ``dJ/dtheta`` (static).

    Returns:
        :class:`PolicyEvaluation` ``(J, grad, prediction)``; ``grad`` is ``None``
        when ``gradient`` is false.

    Example:
        >>> import jax.numpy as jnp, numpy as np
        >>> from simpilco.engine import (GPDynamics, Gaussian, RBFPolicy, SaturatingCost,
        ...     dynamics_features, evaluate_policy, fit_gp, zero_reference)
        >>> rng = np.random.default_rng(0)
        >>> states, controls = rng.uniform(-3, 3, (30, 2)), rng.uniform(-2, 2, (30, 1))
        >>> fit = fit_gp(dynamics_features(states, controls, (1,)), 0.1 * np.tanh(states))
        >>> policy = RBFPolicy(2, 1, u_max=2.5, angle_indices=(1,), n_centres=5)
        >>> params = policy.init_params(0, np.zeros(2), 0.01 * np.eye(2))
        >>> cost = SaturatingCost(jnp.array([[0.0, 0, 1, 0], [0, 0, 0, -1]]),
        ...                       jnp.array([0.0, 1.0]), jnp.array(0.5))
        >>> model = GPDynamics(fit.posterior, zero_reference(20, 2, 1), (1,))
        >>> init = Gaussian(jnp.zeros(2), 0.01 * jnp.eye(2))
        >>> J, grad, prediction = evaluate_policy(policy, params, model, cost, init)
        >>> prediction.means.shape
        (21, 2)

    References:
        M. P. Deisenroth and C. E. Rasmussen, PILCO: A Model-Based and
        Data-Efficient Approach to Policy Search, ICML 2011 (``J``, the
        moment-matching recursion, the gradient). The thesis *Model-based
        reinforcement learning using a simplified robot model*, eq. 3.4-3.13:
        the difference model.
    """
    args = (policy, model, cost, init)
    if not gradient:
        J, prediction = _expected_long_term_cost(params, *args)
        return PolicyEvaluation(J, None, prediction)
    value_and_grad = jax.value_and_grad(_expected_long_term_cost, has_aux=True)
    (J, prediction), grad = value_and_grad(params, *args)
    return PolicyEvaluation(J, grad, prediction)
