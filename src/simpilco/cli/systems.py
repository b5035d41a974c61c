"""``simpilco systems`` (the table of named systems) and ``simpilco simulate``."""

from __future__ import annotations

import argparse
from pathlib import Path

from simpilco.cli.common import add_system_args, parse_overrides

__all__ = ["configure_simulate", "configure_systems", "run_simulate", "run_systems"]


def configure_systems(p: argparse.ArgumentParser) -> None:
    """``systems`` takes no arguments."""
    del p


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)


def run_systems(args: argparse.Namespace) -> int:
    """Print one table per physics family: the fields that differ, then those shared."""
    import dataclasses

    from rich import box
    from rich.console import Console
    from rich.table import Table

    from simpilco.systems.registry import ALIASES, DESCRIPTIONS, EXAMPLES, MODEL_ERRORS, NAMED

    console = Console()
    headers = {"k": "k", "u_max": "u_max", "dt": "dt", "duration": "T"}
    for family in dict.fromkeys(c.family for c in NAMED.values()):
        members = [(n, c) for n, c in NAMED.items() if c.family == family]
        fields = [f.name for f in dataclasses.fields(members[0][1])]
        value = {f: [getattr(c, f) for _, c in members] for f in fields}
        columns = [*headers, *(f for f in fields if f not in headers and len(set(value[f])) > 1)]
        table = Table(title=f"{family} systems", title_justify="left", box=box.SIMPLE_HEAD)
        table.add_column("name", no_wrap=True)
        for f in columns:
            table.add_column(headers.get(f, f), justify="right")
        table.add_column("H", justify="right")
        table.add_column("simplified model omits")
        for i, (name, config) in enumerate(members):
            cells = [_fmt(value[f][i]) for f in columns]
            table.add_row(name, *cells, str(config.horizon), DESCRIPTIONS[name])
        console.print(table)
        shared = ", ".join(f"{f}={_fmt(value[f][0])}" for f in fields if f not in columns)
        console.print(f"every {family} system also has: {shared}", highlight=False, markup=False)
        for name, _ in members:
            if name in MODEL_ERRORS:
                wrong = ", ".join(f"{f}={_fmt(v)}" for f, v in MODEL_ERRORS[name])
                line = f"simplified model of {name}: {wrong}"
                console.print(line, highlight=False, markup=False)
        console.print()
    aliases = ", ".join(f"{a} = {t}" for a, t in ALIASES.items())
    console.print(f"aliases: {aliases}", highlight=False, markup=False)
    console.print(
        "written as a user writes one (simpilco.systems.examples; --set takes the factory's "
        "arguments):",
        highlight=False,
        markup=False,
    )
    for name, (factory, omits) in EXAMPLES.items():
        console.print(f"  {name}: omits {omits}; {factory}", highlight=False, markup=False)
    console.print(
        "k stiffness [N/m], u_max control limit, dt control period [s], T duration [s], "
        "H = T/dt steps; change any field with --set FIELD=VALUE",
        highlight=False,
        markup=False,
    )
    return 0


def configure_simulate(p: argparse.ArgumentParser) -> None:
    """``--system``, ``--set``, ``--policy``, ``--seed`` and ``--out``."""
    from simpilco.systems.side_by_side import POLICIES

    add_system_args(p)
    p.add_argument(
        "--policy",
        choices=POLICIES,
        default="swing",
        help="swing: energy-pumping feedback to the top; random: uniform in ±u_max held "
        "per period; zero: no input (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/simulate"),
        help="output folder (default %(default)s)",
    )


def run_simulate(args: argparse.Namespace) -> int:
    """Run the real system and the simplified model under one policy; write the plot and data."""
    from simpilco.systems import get_system
    from simpilco.systems.side_by_side import plot_side_by_side, side_by_side

    system = get_system(args.system, **parse_overrides(args.overrides))
    result = side_by_side(system, args.policy, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    png, npz = args.out / "simulate.png", args.out / "simulate.npz"
    result.to_npz(npz)
    plot_side_by_side(result, system, png)
    gap = abs(result.real[-1] - result.simplified[-1])
    print(f"{system.name}: {system.horizon} steps of {system.dt:g} s, policy {args.policy}")
    for name, g in zip(system.state_names, gap, strict=True):
        print(f"  final |real - simplified| {name}: {g:.3g}")
    print(f"wrote {png}")
    print(f"wrote {npz}")
    return 0
