"""Command-line flags generated from the learner's option specifications.

Each option (:class:`OptionSpecification`, which
:func:`simpilco.learners.config.option_specs` lists) becomes one flag, named
after it with dashes:

* an ``int``, ``float`` or ``str`` option ``name`` -> ``--name VALUE``
  (``str`` options with choices take one of them);
* a ``bool`` option off by default -> ``--name`` turns it on;
* a ``bool`` option on by default -> ``--no-name`` turns it off.

:data:`ALIASES` keeps the few flags of version 0.1.0 that do not follow
this rule. No flag has a parser default, so :func:`given_options` returns
exactly the options the user gave: an option that does not apply to the
chosen learner is an error only when it is given.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, Protocol

__all__ = ["ALIASES", "OptionSpecification", "add_option_flags", "flags", "given_options"]

ALIASES: dict[str, str] = {"confirm_rollouts": "--confirm", "cma_anchor": "--plain-cma"}
"""Option name -> a second flag that does the same as the generated one."""

_METAVARS: dict[type, str] = {int: "N", float: "X", str: "TEXT"}


class OptionSpecification(Protocol):
    """What the flag generator reads of one learner option."""

    @property
    def name(self) -> str:
        """Flat option name, e.g. ``"cma_sigma"``."""

    @property
    def type(self) -> type:
        """``int``, ``float``, ``bool`` or ``str``."""

    @property
    def default(self) -> Any:
        """The value the option has when it is not given."""

    @property
    def help(self) -> str:
        """What a value means, for a command-line reader."""

    @property
    def learners(self) -> tuple[str, ...]:
        """The learners the option applies to."""

    @property
    def choices(self) -> tuple[str, ...] | None:
        """The allowed values of a ``str`` option, or ``None``."""


def flags(spec: OptionSpecification) -> tuple[str, ...]:
    """The flag of an option (``--no-name`` for a ``bool`` on by default), then its alias."""
    dashed = spec.name.replace("_", "-")
    flag = f"--no-{dashed}" if spec.type is bool and spec.default else f"--{dashed}"
    alias = ALIASES.get(spec.name)
    return (flag,) if alias is None else (flag, alias)


def _help(spec: OptionSpecification, learners: Sequence[str]) -> str:
    """The option's help, the learners it applies to when not all, then its default."""
    text = spec.help
    if set(spec.learners) != set(learners):
        text += f" [{', '.join(spec.learners)} only]"
    if spec.type is bool:
        default = "on, this flag turns it off" if spec.default else "off, this flag turns it on"
    else:
        default = spec.default
    return f"{text} (default: {default})".replace("%", "%%")


def add_option_flags(
    parser: argparse.ArgumentParser,
    specs: Sequence[OptionSpecification],
    learners: Sequence[str],
) -> None:
    """Add one flag per option in ``specs`` to a "learner options" group of ``parser``.

    ``learners`` are every learner; an option that applies to fewer says which.
    """
    group = parser.add_argument_group("learner options")
    for spec in specs:
        common = {"dest": spec.name, "default": argparse.SUPPRESS, "help": _help(spec, learners)}
        if spec.type is bool:
            action = "store_false" if spec.default else "store_true"
            group.add_argument(*flags(spec), action=action, **common)
        else:
            metavar = None if spec.choices else _METAVARS[spec.type]
            group.add_argument(
                *flags(spec), type=spec.type, choices=spec.choices, metavar=metavar, **common
            )


def given_options(args: argparse.Namespace, specs: Sequence[OptionSpecification]) -> dict[str, Any]:
    """``{name: value}`` of the options in ``specs`` that the command line gave."""
    given = vars(args)
    return {spec.name: given[spec.name] for spec in specs if spec.name in given}
