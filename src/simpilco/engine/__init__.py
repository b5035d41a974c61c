"""The probabilistic engine: GP dynamics, moment matching, policies, costs, propagation.

It knows Gaussians, kernels and policies, and nothing about which system
it serves. Everything is float64 JAX; the public functions are jitted.

Public API:

* GP: :func:`fit_gp`, :func:`predict`, :func:`posterior`,
  :func:`log_marginal_likelihood`, :class:`GPPosterior`.
* Sparse GP (FITC, shared inducing inputs): :func:`fitc_posterior`,
  :func:`select_inducing_inputs`, :func:`fit_inducing_inputs`,
  :func:`initial_inducing_inputs`; its posterior
  is a :class:`GPPosterior`, so everything below takes it unchanged.
* Moment matching at a Gaussian input: :func:`gp_moments` (mean,
  covariance, input-output coefficient), :func:`augment_angles`,
  :func:`squash_moments`, the ``moments`` method of the policies.
* Policies: :class:`RBFPolicy`, :class:`LinearPolicy` (the :class:`Policy` interface).
* Cost: :class:`SaturatingCost`, :func:`expected_cost`.
* Dynamics models (pytrees): :class:`GPDynamics` (PILCO with a zero
  :class:`Reference`, the thesis' difference model with a nonzero one),
  :class:`RebasedGPDynamics` (the difference model on the simplified rollout
  of the policy evaluated, :func:`deterministic_rollout`) and
  :class:`ResidualDynamics` (a simplified model plus a GP on its
  residuals, or the simplified model alone); one step of the latter:
  :func:`residual_moments`, :func:`simplified_model`.
* Evaluation: :func:`evaluate_policy` gives a :class:`PolicyEvaluation`
  ``(J, grad, prediction)``: the expected long-term cost, its gradient
  and the :class:`Prediction` of the policy on any of those models.
"""

import simpilco._x64  # noqa: F401  (float64 before any array)
from simpilco.engine.cost import SaturatingCost, cost, expected_cost, expected_cost_augmented
from simpilco.engine.evaluation import DynamicsModel, PolicyEvaluation, evaluate_policy
from simpilco.engine.gaussian import Gaussian, MomentMatch
from simpilco.engine.gp import GPFit, fit_gp, posterior, predict
from simpilco.engine.gp_training import log_marginal_likelihood, optimise_hyperparameters
from simpilco.engine.kernel import GPData, GPHyperparameters, GPPosterior, make_data, noise_variance
from simpilco.engine.moment_matching import gp_mean_moments, gp_moments
from simpilco.engine.policies import (
    LinearParams,
    LinearPolicy,
    Policy,
    RBFParams,
    RBFPolicy,
    squash,
    squash_moments,
)
from simpilco.engine.propagation import (
    GPDynamics,
    Prediction,
    Reference,
    dynamics_features,
    zero_reference,
)
from simpilco.engine.rebased import RebasedGPDynamics, deterministic_rollout
from simpilco.engine.residual import (
    ResidualDynamics,
    StepMoments,
    residual_moments,
    simplified_model,
)
from simpilco.engine.sparse_gp import (
    SparseGPFit,
    fit_inducing_inputs,
    fitc_negative_log_likelihood,
    fitc_posterior,
    initial_inducing_inputs,
    select_inducing_inputs,
)
from simpilco.engine.trig import augment_angles, feature_moments, features, sin_moments

__all__ = [
    "Gaussian",
    "MomentMatch",
    "GPData",
    "GPFit",
    "GPHyperparameters",
    "GPPosterior",
    "fit_gp",
    "log_marginal_likelihood",
    "make_data",
    "noise_variance",
    "optimise_hyperparameters",
    "posterior",
    "predict",
    "SparseGPFit",
    "fit_inducing_inputs",
    "fitc_negative_log_likelihood",
    "fitc_posterior",
    "initial_inducing_inputs",
    "select_inducing_inputs",
    "gp_moments",
    "gp_mean_moments",
    "augment_angles",
    "feature_moments",
    "features",
    "sin_moments",
    "Policy",
    "RBFPolicy",
    "RBFParams",
    "LinearPolicy",
    "LinearParams",
    "squash",
    "squash_moments",
    "SaturatingCost",
    "cost",
    "expected_cost",
    "expected_cost_augmented",
    "Prediction",
    "Reference",
    "dynamics_features",
    "zero_reference",
    "GPDynamics",
    "RebasedGPDynamics",
    "ResidualDynamics",
    "StepMoments",
    "residual_moments",
    "simplified_model",
    "deterministic_rollout",
    "DynamicsModel",
    "PolicyEvaluation",
    "evaluate_policy",
]
