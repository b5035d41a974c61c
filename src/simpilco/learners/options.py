"""Each learner's options: one frozen record per learner, and their command-line view.

A learning run is fixed by a :class:`~simpilco.learners.config.LearnerConfig`
(what every learner shares) and the options record of its learner:

* ``pilco``: :class:`PilcoOptions`;
* ``difference``: :class:`DifferenceOptions` (its CMA-ES start, :class:`CMAOptions`);
* ``residual``: :class:`ResidualOptions` (the same CMA-ES start, the model correction,
  the replanned policy search).

An option belongs to the records of the learners that use it, so a
combination no learner runs (a reference input for ``residual``, a force
correction for ``pilco``) cannot be written down. Every field carries its
help text in ``metadata["help"]``, written for a command-line reader;
:func:`~simpilco.learners.config.option_specs` lists them with the flat names that the command line,
:func:`simpilco.learners.learn` and ``config.json`` use (a field of the
nested record is prefixed by its ``flat_prefix``: ``cma_sigma``).

This module imports nothing heavy (no JAX): the command line builds its
help from it.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar

from simpilco.errors import ConfigError

__all__ = [
    "CMAOptions",
    "CORRECTIONS",
    "DifferenceOptions",
    "LEARNER_OPTIONS",
    "LEARNERS",
    "MOMENT_METHODS",
    "OptionSpec",
    "PilcoOptions",
    "REPLAN_CONTINUATIONS",
    "REPLAN_SELECTIONS",
    "ResidualOptions",
    "check_range",
    "option_field",
    "flat_options",
    "options_from_flat",
    "record",
]

MOMENT_METHODS = ("linearise", "unscented")
"""How ``residual`` pushes a Gaussian through the simplified model
(:mod:`simpilco.engine.residual`)."""

CORRECTIONS = ("auto", "force", "parameters", "none")
"""``residual``'s model corrections: a fitted force (:mod:`simpilco.learners.correction`),
the force with the simplified model's masses and lengths refitted, or none; ``auto``
fits both and keeps the refit where it explains what the force leaves
(:mod:`simpilco.learners.correction_choice`)."""

REPLAN_SELECTIONS = ("predicted", "sampled")
"""How ``residual``'s replanned search picks the policy to run."""

REPLAN_CONTINUATIONS = ("chosen", "every")
"""Which CMA-ES runs of ``residual``'s replanned search its continuation refines."""


def option_field(default: Any, help: str, *, low: float | None = None, choices=None):
    """A dataclass field with its help text, lower bound and choices in its metadata."""
    return field(default=default, metadata={"help": help, "low": low, "choices": choices})


def record(cls: type) -> type:
    """A frozen dataclass whose fields are checked by :func:`check_range` when it is made."""
    cls.__post_init__ = lambda self: check_range(self)
    return dataclass(frozen=True)(cls)


@record
class CMAOptions:
    """The CMA-ES search for a first policy on the simplified model (thesis sec. 3.3.1)."""

    flat_prefix: ClassVar[str] = "cma_"

    sigma: float = option_field(1.0, "initial CMA-ES step size", low=0.0)
    popsize: int = option_field(
        0,
        "CMA-ES population; 0 is automatic: pycma's default 4 + 3 ln n for the anchored search "
        "on a system of one degree of freedom (10 on a pendulum), else 40",
        low=0,
    )
    generations: int = option_field(450, "most CMA-ES generations, over all its runs", low=1)
    anchor: bool = option_field(
        True,
        "on a system with a goal state, fit half the policy's centres to the LQR of the "
        "simplified model at the goal and search only the rest; false: plain CMA-ES on every "
        "policy parameter, as in the thesis",
    )
    refine_iterations: int = option_field(
        200,
        "L-BFGS iterations that refine the CMA-ES policy on its expected cost under the "
        "Gaussian propagation of the simplified model; 0 keeps the CMA-ES policy (the thesis)",
        low=0,
    )

    def for_system(self, goal_state: object | None) -> CMAOptions:
        """The search that runs on a system with ``goal_state``: anchored only if asked for
        and the system has a goal state (else the plain search)."""
        return dataclasses.replace(self, anchor=self.anchor and goal_state is not None)


@record
class PilcoOptions:
    """Standard PILCO (Deisenroth & Rasmussen 2011)."""

    initial_rollouts: int = option_field(
        1, "rollouts with random controls before the first GP is trained", low=1
    )


@record
class DifferenceOptions:
    """The thesis method: a GP on the difference from a simplified-model reference."""

    cma: CMAOptions = field(default_factory=CMAOptions)
    reference_inputs: bool = option_field(
        False, "the GP also takes the reference state x^A_t as input (beyond the thesis)"
    )
    rebase_reference: bool = option_field(
        False,
        "the reference is the simplified-model rollout of each policy: of the one evaluated "
        "in the policy search, and of the one that made each real rollout in the GP's "
        "training data (beyond the thesis)",
    )


@record
class ResidualOptions:
    """The simplified model plus a GP on its one-step errors (beyond the thesis)."""

    cma: CMAOptions = field(default_factory=CMAOptions)
    residual_moments: str = option_field(
        "linearise",
        "how the state distribution is pushed through the simplified model: by linearisation "
        "about its mean or by the unscented transform",
        choices=MOMENT_METHODS,
    )
    correction: str = option_field(
        "auto",
        "fit a force on the actuated coordinates to the real data before the GP is trained "
        "(force), the force and the simplified model's masses and lengths (parameters; a "
        "system that names them, as the built-in ones do), both and keep the masses and "
        "lengths where they leave at most half the one-step error the force alone leaves "
        "(auto), or train the GP on the simplified model's own errors (none)",
        choices=CORRECTIONS,
    )
    held_force: bool = option_field(
        False,
        "hold the fitted force at its value at the start of each control period instead of "
        "letting it act along the integration (the model of version 0.1.0's first runs)",
    )
    noisy_observations: bool = option_field(
        True,
        "the prediction lets the policy act on the state plus the noise the GP learned "
        "(half its noise variance: a residual target holds two observations' noise), as the "
        "real policy acts on a measured state; false: on the latent state, as PILCO",
    )
    replan: bool = option_field(
        True,
        "each iteration also runs CMA-ES on the corrected model and chooses the policy to run "
        "by replan_select",
    )
    replan_select: str = option_field(
        "sampled",
        "how the replanned search picks the policy to run: the lower predicted J of the two "
        "L-BFGS results (predicted), or the lowest mean cost of sampled rollouts of the "
        "corrected model plus the GP's mean among every candidate (sampled)",
        choices=REPLAN_SELECTIONS,
    )
    replan_generations: int = option_field(
        300,
        "most CMA-ES generations of each replanned search, over its runs; 0 gives it the first "
        "search's cma_generations",
        low=0,
    )
    replan_extension: int = option_field(
        300,
        "most CMA-ES generations a replanned search adds to its chosen run while that run's "
        "policy fails on the corrected model from the mean start or from more than half of "
        "its held-out starts; 0 stops at replan_generations",
        low=0,
    )
    replan_continue: str = option_field(
        "chosen",
        "with replan_select = sampled, refine by continuation only the policy of the CMA-ES run "
        "the replanned search's success check chose (chosen), or that of every run (every: "
        "more candidates, a continuation's time for each run)",
        choices=REPLAN_CONTINUATIONS,
    )
    warm_from_first: bool = option_field(
        False,
        "with replan, the first learned iteration also refines the first policy (found on the "
        "simplified model) by L-BFGS on the learned model and offers the result to the choice; "
        "false: the choice gets that policy as it is",
    )


Options = PilcoOptions | DifferenceOptions | ResidualOptions

LEARNER_OPTIONS: dict[str, type] = {
    "pilco": PilcoOptions,
    "difference": DifferenceOptions,
    "residual": ResidualOptions,
}
"""The options record of each learner, by name."""

LEARNERS = tuple(LEARNER_OPTIONS)
"""Learners available: standard PILCO, the thesis' difference method and the residual model."""


@dataclass(frozen=True)
class OptionSpec:
    """One option as the command line and the keyword API see it.

    Attributes:
        name: flat name (``"cma_sigma"``, ``"n_centres"``, ``"correction"``).
        type: ``int``, ``float``, ``bool`` or ``str``.
        default: its default value.
        help: what a value means, for a command-line reader.
        learners: the learners it applies to.
        choices: the allowed values of a ``str`` option, else ``None``.
    """

    name: str
    type: type
    default: Any
    help: str
    learners: tuple[str, ...]
    choices: tuple[str, ...] | None = None


def _leaves(record_type: type, prefix: str = "") -> list[tuple[str, dataclasses.Field, type]]:
    """``(flat name, field, type)`` of every non-record field of a record type, nested ones
    prefixed by their record's ``flat_prefix`` (``cma_sigma``)."""
    hints = typing.get_type_hints(record_type)
    out = []
    for f in dataclasses.fields(record_type):
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            out += _leaves(kind, prefix + kind.flat_prefix)
        else:
            out.append((prefix + f.name, f, kind))
    return out


def specs_of(record_type: type, learners: tuple[str, ...]) -> list[OptionSpec]:
    specs = []
    for name, f, kind in _leaves(record_type):
        if "help" not in f.metadata:
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        specs.append(
            OptionSpec(name, kind, default, f.metadata["help"], learners, f.metadata["choices"])
        )
    return specs


def check_range(record: Any) -> None:
    """Check every field of a record against its metadata: type, lower bound, choices.

    Raises :class:`~simpilco.errors.ConfigError` naming the field and the allowed range.
    """
    hints = typing.get_type_hints(type(record))
    prefix = getattr(record, "flat_prefix", "")
    for f in dataclasses.fields(record):
        value, kind, meta = getattr(record, f.name), hints[f.name], f.metadata
        if "help" not in meta:
            continue
        name = prefix + f.name
        if kind is bool and not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        if kind is int and (not isinstance(value, int) or isinstance(value, bool)):
            raise ConfigError(f"{name} must be an integer >= {meta['low']:g}, got {value!r}")
        if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise ConfigError(f"{name} must be a number > {meta['low']:g}, got {value!r}")
        low = meta["low"]
        if kind is int and low is not None and value < low:
            raise ConfigError(f"{name} must be an integer >= {low:g}, got {value!r}")
        if kind is float and low is not None and not value > low:
            raise ConfigError(f"{name} must be > {low:g}, got {value!r}")
        if meta["choices"] is not None and value not in meta["choices"]:
            choices = ", ".join(meta["choices"])
            raise ConfigError(f"{name} must be one of {choices}, got {value!r}")


def options_from_flat(learner: str, flat: dict[str, Any], *, strict: bool = True) -> Options:
    """The options record of ``learner`` from flat names (``cma_sigma=2.0``).

    With ``strict``, a name that is another learner's option is an error
    naming the learners it applies to; without, it is ignored (version
    0.1.0 wrote every learner's options into every ``config.json``).
    """
    record_type = LEARNER_OPTIONS[learner]
    own = {name for name, _, _ in _leaves(record_type)}
    others = {n for t in LEARNER_OPTIONS.values() for n, _, _ in _leaves(t)} - own
    stray = sorted(set(flat) & others)
    if stray and strict:
        name = stray[0]
        users = [other for other, t in LEARNER_OPTIONS.items() if name in _names(t)]
        raise ConfigError(
            f"{name} applies to the {' and '.join(users)} learner{'s' if len(users) > 1 else ''} "
            f"only, not {learner}"
        )
    unknown = sorted(set(flat) - own - others)
    if unknown:
        raise ConfigError(f"unknown learner configuration field(s): {', '.join(unknown)}")
    return _build(record_type, {k: v for k, v in flat.items() if k in own})


def _names(record_type: type) -> set[str]:
    return {name for name, _, _ in _leaves(record_type)}


def _build(record_type: type, flat: dict[str, Any], prefix: str = "") -> Any:
    hints = typing.get_type_hints(record_type)
    values = {}
    for f in dataclasses.fields(record_type):
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            values[f.name] = _build(kind, flat, prefix + kind.flat_prefix)
        elif prefix + f.name in flat:
            values[f.name] = flat[prefix + f.name]
    return record_type(**values)


def flat_options(record: Any, prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`options_from_flat`: ``{flat name: value}`` of a record."""
    out = {}
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if dataclasses.is_dataclass(value):
            out |= flat_options(value, prefix + value.flat_prefix)
        else:
            out[prefix + f.name] = value
    return out
