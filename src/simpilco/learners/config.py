"""The learner's configuration: a frozen dataclass saved beside the results."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from simpilco.engine.residual import METHODS as RESIDUAL_METHODS
from simpilco.errors import ConfigError
from simpilco.learners.correction import CORRECTIONS

REPLAN_SELECTIONS = ("predicted", "sampled")
"""How ``residual``'s replan picks the policy to run (:class:`LearnerConfig`, ``replan_select``)."""

__all__ = ["LEARNERS", "LearnerConfig"]

LEARNERS = ("pilco", "difference", "residual")
"""Learners available: standard PILCO, the thesis' difference method, and the
residual model (simplified model plus a GP on its one-step errors)."""


@dataclass(frozen=True)
class LearnerConfig:
    """Everything that defines a learning run (with the seed, it fixes the result).

    Attributes:
        learner: ``"pilco"``, ``"difference"`` or ``"residual"``.
        system: a named system (``simpilco systems`` lists them).
        system_overrides: fields of the system's configuration to replace.
        seed: seeds every random choice of the run.
        max_rollouts: budget of real rollouts, initial ones included (>= 1).
        initial_rollouts: ``pilco`` only: rollouts with random controls before
            the first GP is trained (>= 1).
        confirm_rollouts: further learning iterations run after the first
            success, to check that it holds (>= 0).
        n_centres: RBF basis functions of the policy; 0 picks the default
            (20; PILCO's 100 for ``pilco`` and ``residual`` on a cart-pole).
        policy_iterations: L-BFGS iterations per policy optimisation; 0 picks
            the default (100; PILCO's 150 on a cart-pole).
        policy_restarts: restarts from a perturbed point when the line
            search stalls (>= 0).
        gp_restarts: random restarts of the first GP hyperparameter training
            (>= 0); later trainings start from the previous optimum and
            PILCO's default start instead.
        gp_iterations: L-BFGS iterations per GP hyperparameter start (>= 1).
        inducing_inputs: once the training set has more points than this,
            the policy is optimised on a FITC sparse GP with this many
            inducing inputs spread over the data
            (:func:`~simpilco.engine.sparse_gp.select_inducing_inputs`;
            PILCO uses 300); 0 keeps the exact GP at every size.
        cma_sigma: initial CMA-ES step size (> 0), ``difference`` and ``residual``.
        cma_popsize: CMA-ES population (40); 0 uses pycma's default ``4 + 3 ln n``.
        cma_generations: most CMA-ES generations, over all runs (>= 1).
        cma_anchor: ``difference`` and ``residual`` on a system with a ``goal_state``: fit half
            the policy's centres to the goal LQR and search only the rest
            (:mod:`simpilco.learners.initial_policy`); ``False``: plain CMA-ES
            on every policy parameter, as in the thesis.
        cma_refine_iterations: ``difference`` and ``residual``: L-BFGS iterations
            that refine the CMA-ES policy on its expected cost under the
            Gaussian propagation of the simplified model
            (:func:`~simpilco.learners.initial_policy.refine_under_propagation`);
            0 keeps the CMA-ES policy as it is (the thesis).
        reference_inputs: ``difference`` only: the GP also takes the
            reference state ``x^A_t`` as input (beyond the thesis;
            :mod:`simpilco.learners.frame`).
        residual_moments: ``residual``: how the state distribution is pushed
            through the simplified model, ``"linearise"`` (about the mean) or
            ``"unscented"`` (:mod:`simpilco.engine.residual`).
        correction: ``residual``: ``"force"`` fits a force on the actuated
            coordinates to the real data before the GP is trained
            (:mod:`simpilco.learners.correction`); ``"none"`` trains the GP
            on the simplified model's own errors.
        held_force: ``residual`` with the force: hold it at its value at the
            start of each control period instead of letting it act along the
            integration (the model of runs made before session 7, which keep it).
        replan: ``residual``: every iteration also runs the CMA-ES search on
            the corrected model, and picks the policy to run by ``replan_select``.
        replan_select: ``residual`` with ``replan``: ``"predicted"`` keeps
            whichever policy, the search's after refinement and L-BFGS or the
            previous one after L-BFGS, has the lower predicted ``J`` (runs made
            before session 9 keep it); ``"sampled"`` (the default) refines the
            CMA-ES policy by continuation instead
            (:func:`~simpilco.learners.initial_policy.refine_by_continuation`)
            and picks, among the CMA-ES policy, every stage of the
            continuation and the two L-BFGS results, the one with the lowest
            mean cost of sampled rollouts of the corrected model plus the GP's
            mean (:func:`~simpilco.learners.residual.with_gp_mean`).
        plots: write figures after each iteration.
    """

    learner: str = "difference"
    system: str = "pendulum-spring/k100"
    system_overrides: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    max_rollouts: int = 15
    initial_rollouts: int = 1
    confirm_rollouts: int = 0
    n_centres: int = 0
    policy_iterations: int = 0
    policy_restarts: int = 1
    gp_restarts: int = 1
    gp_iterations: int = 200
    inducing_inputs: int = 0
    cma_sigma: float = 1.0
    cma_popsize: int = 40
    cma_generations: int = 900
    cma_anchor: bool = True
    cma_refine_iterations: int = 200
    residual_moments: str = "linearise"
    reference_inputs: bool = False
    correction: str = "force"
    held_force: bool = False
    replan: bool = True
    replan_select: str = "sampled"
    plots: bool = True

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise ConfigError(
                f"unknown learner {self.learner!r}; known learners: {', '.join(LEARNERS)}"
            )
        _at_least(self, "max_rollouts", 1)
        _at_least(self, "initial_rollouts", 1)
        _at_least(self, "confirm_rollouts", 0)
        _at_least(self, "n_centres", 0)
        _at_least(self, "policy_iterations", 0)
        _at_least(self, "policy_restarts", 0)
        _at_least(self, "gp_restarts", 0)
        _at_least(self, "gp_iterations", 1)
        _at_least(self, "inducing_inputs", 0)
        _at_least(self, "cma_popsize", 0)
        _at_least(self, "cma_generations", 1)
        _at_least(self, "cma_refine_iterations", 0)
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        _one_of(self, "residual_moments", RESIDUAL_METHODS)
        for name in ("reference_inputs", "replan", "cma_anchor", "held_force"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.reference_inputs and self.learner != "difference":
            raise ConfigError(
                f"reference_inputs applies to the difference learner only, not {self.learner}"
            )
        _one_of(self, "correction", CORRECTIONS)
        _one_of(self, "replan_select", REPLAN_SELECTIONS)
        if not self.cma_sigma > 0:
            raise ConfigError(f"cma_sigma must be > 0, got {self.cma_sigma!r}")
        if self.learner == "pilco" and self.initial_rollouts >= self.max_rollouts:
            raise ConfigError(
                f"max_rollouts must be > initial_rollouts ({self.initial_rollouts}) for pilco, "
                f"got {self.max_rollouts}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnerConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error.

        A field missing from ``data`` that :data:`ADDED_LATER` names takes the
        value that reproduces runs made before it existed.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown learner configuration field(s): {', '.join(unknown)}")
        return cls(**{**ADDED_LATER, **data})


ADDED_LATER: dict[str, Any] = {
    "correction": "none",
    "replan": False,
    "held_force": True,
    "replan_select": "predicted",
}
"""Fields added after the first runs, with the value that means "as before"
(an older ``config.json`` without them resumes as it was made)."""


def _one_of(config: LearnerConfig, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(config, name)
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def _at_least(config: LearnerConfig, name: str, low: int) -> None:
    value = getattr(config, name)
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
