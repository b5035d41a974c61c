"""The learner's configuration: a frozen record saved beside the results.

:class:`LearnerConfig` holds what every learner shares and, in ``options``,
the record of its own learner (:mod:`simpilco.learners.options`). Its plain
form (``config.json``, the keyword API, the command line) is flat: the shared
fields and the learner's options side by side (``cma_sigma``, ``correction``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from simpilco.errors import ConfigError
from simpilco.learners.options import (
    LEARNER_OPTIONS,
    LEARNERS,
    Options,
    OptionSpec,
    PilcoOptions,
    check_range,
    flat_options,
    option_field,
    options_from_flat,
    specs_of,
)

__all__ = ["ADDED_LATER", "LEARNERS", "LearnerConfig", "OptionSpec", "option_specs"]


@dataclass(frozen=True)
class LearnerConfig:
    """Everything that defines a learning run (with the seed, it fixes the result).

    Attributes:
        learner: ``"pilco"``, ``"difference"`` or ``"residual"``.
        system: a named system (``simpilco systems`` lists them) or a factory spec.
        system_overrides: fields of the system's configuration to replace.
        seed: seeds every random choice of the run (>= 0).
        options: the learner's options record (:data:`~simpilco.learners.options.LEARNER_OPTIONS`).
        The other fields' meanings are their help texts (``simpilco learn --help``).
    """

    learner: str = "difference"
    system: str = "pendulum-spring/k100"
    system_overrides: dict[str, Any] = field(default_factory=dict)
    seed: int = option_field(0, "seeds every random choice of the run", low=0)
    max_rollouts: int = option_field(15, "budget of real rollouts, initial ones included", low=1)
    confirm_rollouts: int = option_field(
        1,
        "further learning iterations after the first success, to check that it holds "
        "(the first learns from the successful rollout); 0 stops at the first success",
        low=0,
    )
    n_centres: int = option_field(
        0,
        "RBF basis functions of the policy; 0 picks the default (20; PILCO's 100 for pilco "
        "and residual on a cart-pole)",
        low=0,
    )
    policy_iterations: int = option_field(
        0,
        "L-BFGS iterations per policy optimisation; 0 picks the default (100; PILCO's 150 "
        "on a cart-pole)",
        low=0,
    )
    policy_restarts: int = option_field(
        1, "policy optimisation restarts from a perturbed point when the line search stalls", low=0
    )
    gp_restarts: int = option_field(
        1,
        "random restarts of the first GP hyperparameter training; later trainings start from "
        "the previous optimum and PILCO's default start",
        low=0,
    )
    gp_iterations: int = option_field(200, "L-BFGS iterations per GP hyperparameter start", low=1)
    inducing_inputs: int = option_field(
        0,
        "once the training set has more points than this, the policy is optimised on a FITC "
        "sparse GP with this many inducing inputs (PILCO uses 300); 0 keeps the exact GP",
        low=0,
    )
    plots: bool = option_field(True, "write figures after each rollout")
    options: Options | None = None

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise ConfigError(
                f"unknown learner {self.learner!r}; known learners: {', '.join(LEARNERS)}"
            )
        if self.options is None:
            object.__setattr__(self, "options", LEARNER_OPTIONS[self.learner]())
        if not isinstance(self.options, LEARNER_OPTIONS[self.learner]):
            raise ConfigError(
                f"options of the {self.learner} learner must be a "
                f"{LEARNER_OPTIONS[self.learner].__name__}, got {type(self.options).__name__}"
            )
        check_range(self)
        if isinstance(self.options, PilcoOptions) and (
            self.options.initial_rollouts >= self.max_rollouts
        ):
            raise ConfigError(
                f"max_rollouts must be > initial_rollouts ({self.options.initial_rollouts}) "
                f"for pilco, got {self.max_rollouts}"
            )

    @classmethod
    def build(cls, learner: str = "difference", **flat: Any) -> LearnerConfig:
        """A configuration from flat names, as the keyword API and the command line give them.

        ``flat`` holds shared fields (``seed``, ``max_rollouts``, ...) and options of
        ``learner`` (``cma_sigma``, ``correction``, ...); an option of another learner
        is a :class:`~simpilco.errors.ConfigError` naming the learners it applies to.
        """
        return cls._from_flat(learner, flat, strict=True)

    @classmethod
    def _from_flat(cls, learner: Any, flat: dict[str, Any], strict: bool) -> LearnerConfig:
        if learner not in LEARNERS:
            raise ConfigError(f"unknown learner {learner!r}; known learners: {', '.join(LEARNERS)}")
        shared = {f.name for f in dataclasses.fields(cls)} - {"learner", "options"}
        options = options_from_flat(
            learner, {k: v for k, v in flat.items() if k not in shared}, strict=strict
        )
        return cls(learner=learner, options=options, **{k: flat[k] for k in shared & set(flat)})

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the shared fields and the learner's options, flat."""
        shared = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        del shared["options"]
        return shared | flat_options(self.options)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnerConfig:
        """Inverse of :meth:`to_dict`; an unknown key is an error.

        Reads the ``config.json`` of every version: options of other learners
        (version 0.1.0 wrote every learner's) are ignored, and a field missing
        from ``data`` that :data:`ADDED_LATER` names takes the value that
        reproduces the runs made before it existed.
        """
        data = dict(data)
        learner = data.pop("learner", "difference")
        return cls._from_flat(learner, {**ADDED_LATER, **data}, strict=False)


ADDED_LATER: dict[str, Any] = {
    "correction": "none",
    "replan": False,
    "held_force": True,
    "replan_select": "predicted",
    "replan_generations": 0,
    "noisy_observations": False,
    "replan_continue": "chosen",
    "warm_from_first": True,
    "replan_extension": 0,
}
"""``residual`` options added after its first runs, with the value that means "as
before" (an older ``config.json`` without them resumes as it was made)."""


def option_specs() -> tuple[OptionSpec, ...]:
    """Every learn option: the shared fields of :class:`LearnerConfig` (less ``learner``,
    ``system``, ``system_overrides``, ``seed`` and ``options``), then each learner's, once
    each, with the learners it applies to."""
    specs = {s.name: s for s in specs_of(LearnerConfig, LEARNERS) if s.name != "seed"}
    for learner, record_type in LEARNER_OPTIONS.items():
        for spec in specs_of(record_type, (learner,)):
            known = specs.get(spec.name)
            learners = (known.learners if known else ()) + (learner,)
            specs[spec.name] = dataclasses.replace(spec, learners=learners)
    return tuple(specs.values())
