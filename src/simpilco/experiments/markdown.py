"""The Markdown of ``report.md``: header, targets, per-configuration tables and captions.

Each function returns the report's lines for one part; wall time is each
run's own, from its ``summary.json``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from simpilco.experiments.collect import RunData
from simpilco.experiments.figures import representative, rollout_figure
from simpilco.experiments.machine import machine_info
from simpilco.experiments.statistics import format_number, median_iqr, success_interval
from simpilco.experiments.suite import SUITES, THESIS
from simpilco.experiments.targets import Target, check_targets
from simpilco.learners.config import LEARNERS, LearnerConfig
from simpilco.learners.strategies import strategy

__all__ = [
    "detail_table",
    "failures",
    "header",
    "representative_section",
    "targets_section",
    "thesis_table",
]

_THESIS_NAMES = {"difference": "Our Algorithm", "pilco": "PILCO"}


def _budget(runs: list[RunData]) -> int:
    return max(r.summary.max_rollouts for r in runs)


def thesis_table(system: str, by_learner: dict[str, list[RunData]]) -> list[str]:
    """The thesis' table for ``system`` (one run) beside ours (median [IQR] over seeds)."""
    table = THESIS.get(system)
    lines = [
        "| | Number of iterations | Total used time |",
        "| --- | ---: | ---: |",
    ]
    rank = {name: i for i, name in enumerate(_THESIS_NAMES)}  # the thesis' method, PILCO, ours
    for learner in sorted(LEARNERS, key=lambda name: rank.get(name, len(rank))):
        if table is not None and learner in table.rows:
            row = table.rows[learner]
            lines.append(
                f"| {_THESIS_NAMES[learner]} (thesis, one run) | {row.iterations} | "
                f"{row.seconds:.0f} s |"
            )
        runs = by_learner.get(learner, [])
        if runs:
            iterations = median_iqr([r.iterations() for r in runs])
            wall = median_iqr([r.summary.wall_seconds for r in runs], unit=" s")
            lines.append(
                f"| `{learner}` (here: median [IQR] of {len(runs)} seed"
                f"{'s' * (len(runs) != 1)}) | {iterations} | {wall} |"
            )
    if table is not None:
        lines += ["", f"Thesis numbers: {table.source}."]
    return lines


def detail_table(by_learner: dict[str, list[RunData]]) -> list[str]:
    """Success, rollouts to success and where the time went, learner by learner (the real
    interaction in the system's own time unit, wall-clock times in seconds)."""
    units = {r.summary.time_unit for runs in by_learner.values() for r in runs}
    unit = units.pop() if len(units) == 1 else "s"
    lines = [
        "| learner | runs | success within budget | real rollouts to success | "
        f"real interaction ({unit}) | wall (s) | GP training (s) | policy optimisation (s) | "
        "other (s) | real states in the 2σ band |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for learner, runs in by_learner.items():
        if not runs:
            continue
        successes = sum(bool(r.summary.success) for r in runs)
        summaries = [r.summary for r in runs]
        seconds = " | ".join(
            median_iqr(column)
            for column in (
                [s.interaction_seconds for s in summaries],
                [s.wall_seconds for s in summaries],
                [s.gp_seconds for s in summaries],
                [s.policy_seconds for s in summaries],
                [s.other_seconds for s in summaries],
            )
        )
        covered = [c for c in (r.coverage() for r in runs) if c is not None]
        coverage = median_iqr([100 * c for c in covered], " %") if covered else "not recorded"
        low, high = success_interval(successes, len(runs))
        lines.append(
            f"| `{learner}` | {len(runs)} | {successes}/{len(runs)} "
            f"({100 * successes / len(runs):.0f} %; {100 * low:.0f}-{100 * high:.0f} %) | "
            f"{median_iqr([r.to_success() for r in runs])} | {seconds} | {coverage} |"
        )
    lines += [
        "",
        "Success: the share of runs, with its 95 % confidence interval (Wilson's score "
        "interval). Median [interquartile range] over seeds; the 2σ band column is each run's "
        "share of real states inside the predicted mean ± 2σ of an observation (the predicted "
        "state's spread plus the measurement noise the GP learned) over its policy rollouts (a "
        "calibrated prediction: about 95 %). Rollout budget "
        + ", ".join(f"`{k}` {_budget(v)}" for k, v in by_learner.items() if v)
        + " real rollouts (initial ones included).",
    ]
    return lines


def failures(by_learner: dict[str, list[RunData]]) -> list[str]:
    """One line per run without success: how it ended and its last realised cost."""
    lines = []
    for learner, runs in by_learner.items():
        for run in runs:
            if run.summary.success:
                continue
            s = run.summary
            cost = math.nan if s.final_cost is None else s.final_cost
            lines.append(
                f"- `{learner}` seed {s.seed}: {run.outcome} after {s.rollouts} rollout(s), "
                f"{s.wall_seconds:.0f} s; last realised cost {format_number(cost)}"
            )
    return lines


def _in_turn(settings: dict[str, Any], invocations: list[dict], key: str, unit: str) -> str:
    """``settings[key]``, or its values command by command where the commands differed.

    A directory resumed with other workers or budgets ran its runs under
    each in turn; the report names them all, in order ("2100 s, then 7200 s").
    """
    seen = [i["settings"][key] for i in invocations if key in i.get("settings", {})]
    distinct = list(dict.fromkeys(seen)) or [settings.get(key, "?")]
    return ", then ".join(
        f"{v:g}{unit}" if isinstance(v, float) else f"{v}{unit}" for v in distinct
    )


def _versions(invocations: list[dict[str, Any]]) -> str:
    """The simpilco version and commit of each command, in order, each once (``?`` where a
    ``benchmark.json`` of a version before 0.8.0 did not record them)."""
    seen = []
    for invocation in invocations:
        machine = invocation.get("machine", {})
        commit = machine.get("commit")
        seen.append(f"{machine.get('simpilco', '?')}" + (f" (commit {commit})" if commit else ""))
    return ", then ".join(dict.fromkeys(seen))


def _devices(machine: dict[str, Any]) -> str:
    """``", 1 x NVIDIA H100"``: the devices JAX ran on, or ``""`` where not recorded."""
    return f", {machine['jax_devices']}" if machine.get("jax_devices") else ""


def _solvers(machine: dict[str, Any]) -> str:
    """``", SciPy 1.17.1, cma 4.6.0"``, or ``""`` in a record written before they were."""
    named = [("SciPy", machine.get("scipy")), ("cma", machine.get("cma"))]
    return "".join(f", {name} {version}" for name, version in named if version)


def _machine_lines(settings: dict[str, Any] | None) -> list[str]:
    invocations = (settings or {}).get("invocations") or []
    if invocations:
        machine, note = invocations[-1]["machine"], "where the last command ran"
    else:
        machine, note = machine_info(), "where this report was written (no benchmark.json)"
    return [
        f"simpilco: {_versions(invocations or [{'machine': machine}])}.",
        "",
        f"Machine ({note}): {machine['platform']}, {machine['cpu']}, "
        f"{machine['cpu_count']} CPUs; Python {machine['python']}, JAX {machine['jax']} "
        f"(jaxlib {machine['jaxlib']}, backend {machine['jax_backend']}"
        f"{_devices(machine)}), "
        f"NumPy {machine['numpy']}{_solvers(machine)}.",
        "",
        "Wall time is each run's own, from its `summary.json`: GP training, policy "
        "optimisation (CMA-ES included) and the rest (real rollouts, bookkeeping); process "
        "start and imports are not counted. JAX's persistent compilation cache "
        f"(`{machine.get('jax_compilation_cache', '?')}`) was on: runs after the first of a "
        "shape load its compiled programs.",
    ]


def header(settings: dict[str, Any] | None, runs: list[RunData], planned: int | None) -> list[str]:
    """Title, suite, partial-results warning, commands, budgets and machine."""
    suite = (settings or {}).get("suite", "?")
    lines = [f"# Benchmark report: suite `{suite}`", ""]
    if suite in SUITES:
        lines += [f"Suite `{suite}`: {SUITES[suite].description}.", ""]
    complete = sum(r.complete for r in runs)
    if planned is None or complete < planned:
        total = "?" if planned is None else planned
        lines += [
            f"**PARTIAL RESULTS: {complete} of {total} runs finished.** Every number below is "
            "over the finished runs only.",
            "",
        ]
    if suite == "quick":
        lines += [
            "**Quick mode:** tiny budgets that check the pipeline; these numbers are not a "
            "benchmark and the targets are evaluated only to exercise the report.",
            "",
        ]
    invocations = (settings or {}).get("invocations") or []
    if invocations:
        lines += ["Command (every run of this directory; re-running it resumes the suite):", ""]
        lines += [f"    {command}" for command in dict.fromkeys(i["command"] for i in invocations)]
        lines += [""]
    if settings:

        def values(key: str, unit: str = "") -> str:
            return _in_turn(settings, invocations, key, unit)

        at_once = (
            f"Runs as Ray tasks of {settings['ray_cpus']:g} CPU(s) each on the cluster at "
            f"{settings['ray_address']} (a run's wall time was measured with as many runs "
            "sharing its node as the node's CPUs allow)."
            if settings.get("ray_address")
            else f"Runs at once: {values('workers')} (a run's wall time was measured with that "
            "many runs sharing the machine)."
        )
        lines += [
            f"{at_once} Per-run budgets: "
            f"{values('max_rollouts_pendulum')} real rollouts for pendulums, "
            f"{values('max_rollouts_cartpole')} for cart-poles, "
            f"{values('wall_budget', ' s')} of wall-clock time.",
            "",
        ]
    return lines + _machine_lines(settings) + [""]


def targets_section(
    sections: dict[str, dict[str, list[RunData]]], targets: Sequence[Target]
) -> list[str]:
    """The targets table: every target of ``targets`` checked on each configuration."""
    rows, missed = [], []
    for system, by_learner in sections.items():
        for target, measured, met in check_targets(targets, system, by_learner):
            verdict = {True: "yes", False: "**MISSED**", None: "not measured"}[met]
            rows.append(f"| {system} | {target} | {measured} | {verdict} |")
            if met is False:
                missed.append(f"- {system}: {target}; measured {measured}.")
    lines = ["## Targets", ""]
    if not rows:  # e.g. pilco alone on a configuration no target names
        return lines + ["The targets concern none of the learners run here.", ""]
    lines += ["| configuration | target | measured | met |", "| --- | --- | --- | --- |", *rows, ""]
    if missed:
        return lines + [f"Missed targets ({len(missed)}):", "", *missed, ""]
    return lines + ["Every target measured here is met.", ""]


def representative_section(
    system: str, learner: str, runs: list[RunData], figures: Path, written: list[Path]
) -> list[str]:
    """The representative seed's figure and its caption (the figure is added to ``written``)."""
    run = representative(runs)
    drawn = rollout_figure(run, figures)
    if drawn is None:
        return []
    figure, kind = drawn
    written.append(figure)
    seed = run.summary.seed
    if kind == "policy":
        shown = "real rollout against the GP's predicted mean and 2σ band"
    else:
        policy = {"initial": "the CMA-ES policy found on the simplified model"}.get(kind, kind)
        shown = f"real rollout of {policy} (no GP prediction before it)"
    if strategy(learner).models_the_reference(LearnerConfig.from_dict(run.record.learner)):
        shown += "; dashed: the simplified-model reference"
    return [
        f"Representative `{learner}` run (seed {seed}, the median of rollouts to success), "
        f"as the thesis' Figures 4.2-4.8: {shown}; control; per-step cost.",
        "",
        f"![{learner} {system} seed {seed}](figures/{figure.name})",
        "",
    ]
