"""Arguments and value parsing that several subcommands share."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from simpilco.errors import ConfigError

__all__ = ["add_system_args", "parse_overrides"]


def _parse_value(text: str) -> object:
    """``"20"`` -> 20, ``"0.5"`` -> 0.5, ``"0,0.1"`` -> (0.0, 0.1); anything else stays text."""
    if "," in text:
        return tuple(_parse_value(t) for t in text.split(","))
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_overrides(items: Sequence[str]) -> dict[str, object]:
    """Turn ``["k=150", "substeps=20"]`` into ``{"k": 150, "substeps": 20}``."""
    out: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--set expects FIELD=VALUE, got {item!r}")
        out[name.strip()] = _parse_value(value.strip())
    return out


def add_system_args(p: argparse.ArgumentParser) -> None:
    """``--system NAME`` and the repeatable ``--set FIELD=VALUE``."""
    p.add_argument(
        "--system",
        default="pendulum-spring/k100",
        help="named system (see `simpilco systems`); default %(default)s",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="replace a configuration field, e.g. --set k=150 (repeatable)",
    )
