"""The benchmark report: ``results.csv``, ``report.md`` and its figures.

It reads only what the runs left on disk (each run directory's
``summary.json``, ``metrics.jsonl`` and records, the runner's status file
beside it, ``benchmark.json``), so it can be regenerated at any time, also
while a suite is still running (the report then says it is partial).

Statistics over seeds treat a run without success as needing infinitely
many rollouts: a median or quartile that falls on such runs is shown as
"> budget", never as the median of the successful seeds alone. Wall time
is the whole run's, successful or not.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simpilco.benchmark.suite import SUITES, THESIS
from simpilco.learners.config import LEARNERS
from simpilco.systems.registry import MODEL_ERRORS

__all__ = ["RunData", "collect", "quantile", "write_report"]

_THESIS_NAMES = {"difference": "Our Algorithm", "pilco": "PILCO"}
_SUCCESS_RATE_TARGET = 0.8
_RESIDUAL_SUCCESS_RATE_TARGET = 0.9
_PILCO_TARGETS = {"cartpole": 8}
"""Issue 4: most median real rollouts to success of ``pilco`` (published PILCO results)."""
_PILCO_BUDGET_SYSTEMS = {"pendulum-spring/k100": 15, "cartpole-band/k25": 15}
"""Issue 4: ``pilco`` must succeed within this many real rollouts on every seed."""


@dataclass(frozen=True)
class RunData:
    """One run as found on disk.

    Attributes:
        path: its run directory.
        summary: its ``summary.json``.
        metrics: its ``metrics.jsonl`` lines.
        status: the runner's record of it (``{}`` if none).
    """

    path: Path
    summary: dict[str, Any]
    metrics: list[dict[str, Any]]
    status: dict[str, Any]

    @property
    def learner(self) -> str:
        """The learner."""
        return self.summary["learner"]

    @property
    def system(self) -> str:
        """The system."""
        return self.summary["system"]

    @property
    def model_error(self) -> dict[str, float]:
        """The simplified model's wrong parameters, as its ``config.json`` records them
        (looked up by system name for runs recorded before they were kept)."""
        system = (_read_json(self.path / "config.json") or {}).get("system", {})
        if "model_error" in system:
            return dict(system["model_error"])
        return dict(MODEL_ERRORS.get(self.system.split("(")[0], ()))

    @property
    def complete(self) -> bool:
        """Done: success, its rollout budget spent or its wall-clock budget spent."""
        s = self.summary
        if s["success"] or s["rollouts"] >= s["max_rollouts"]:
            return True
        return self.status.get("state") == "wall_budget"

    @property
    def outcome(self) -> str:
        """How it ended, in words."""
        if self.summary["success"]:
            return "success"
        if self.status.get("state") == "error":
            return "error: " + self.status.get("message", "").splitlines()[0]
        if self.status.get("state") == "wall_budget":
            return "stopped at the wall-clock budget"
        if self.complete:
            return "rollout budget spent"
        return "in progress"

    def to_success(self) -> float:
        """Real rollouts to the first success; ``inf`` without one."""
        n = self.summary["rollouts_to_success"]
        return math.inf if n is None else float(n)

    def iterations(self) -> float:
        """Learning iterations to the first success; ``inf`` without one."""
        n = self.summary["learning_iterations"]
        return math.inf if n is None else float(n)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def _metrics(path: Path) -> list[dict[str, Any]]:
    lines = []
    try:
        text = path.read_text()
    except OSError:
        return lines
    for raw in text.splitlines():
        try:
            lines.append(json.loads(raw))
        except json.JSONDecodeError:
            break
    return lines


def collect(out: Path) -> list[RunData]:
    """Every run under ``out/runs`` that has a ``summary.json``, sorted."""
    runs = []
    for summary_path in sorted((Path(out) / "runs").rglob("summary.json")):
        summary = _read_json(summary_path)
        if not isinstance(summary, dict) or "learner" not in summary:
            continue
        run_dir = summary_path.parent
        status = _read_json(run_dir.with_name(run_dir.name + ".json"))
        runs.append(
            RunData(
                run_dir,
                summary,
                _metrics(run_dir / "metrics.jsonl"),
                status if isinstance(status, dict) else {},
            )
        )
    order = {name: i for i, name in enumerate(THESIS)}
    runs.sort(
        key=lambda r: (order.get(r.system, len(order)), r.system, r.learner, r.summary["seed"])
    )
    return runs


# ---- statistics --------------------------------------------------------------------------


def quantile(values: list[float], q: float) -> float:
    """Linear-interpolation quantile that keeps ``inf`` (a run without success) as ``inf``."""
    if not values:
        return math.nan
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low, high = math.floor(position), math.ceil(position)
    if math.isinf(ordered[high]):
        return math.inf
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def _number(value: float, unit: str = "") -> str:
    """``value`` for a table; ``inf`` (a run that stopped without success, by
    its rollout or its wall-clock budget) reads "no success"."""
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "no success"
    text = f"{value:.0f}" if abs(value) >= 10 or value == int(value) else f"{value:.1f}"
    return text + unit


def _median_iqr(values: list[float], unit: str = "") -> str:
    if not values:
        return "–"
    median = _number(quantile(values, 0.5), unit)
    if len(values) == 1:
        return median
    low, high = (_number(quantile(values, q), unit) for q in (0.25, 0.75))
    return f"{median} [{low}, {high}]"


def _budget(runs: list[RunData]) -> int:
    return max(r.summary["max_rollouts"] for r in runs)


# ---- CSV ---------------------------------------------------------------------------------


def write_csv(path: Path, runs: list[RunData], out: Path) -> Path:
    """``results.csv``: one row per run, every ``summary.json`` field plus the runner's state."""
    columns = ["run_dir", "runner_state", "runner_elapsed_seconds", "outcome"]
    for run in runs:
        columns += [k for k in run.summary if k not in columns]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for run in runs:
            row = {k: ("" if v is None else v) for k, v in run.summary.items()}
            row.update(
                run_dir=str(run.path.relative_to(out)),
                runner_state=run.status.get("state", ""),
                runner_elapsed_seconds=run.status.get("elapsed_seconds", ""),
                outcome=run.outcome,
            )
            writer.writerow(row)
    return path


# ---- figures -----------------------------------------------------------------------------


def _slug(system: str) -> str:
    return system.replace("/", "-")


def _thesis_coordinates(system) -> list[int]:
    """State coordinates as in the thesis' figures.

    Figures 4.2-4.4 (pendulum) show the angle; Figures 4.6-4.8 (cart-pole)
    the cart position and velocity, then the pole angle and angular velocity.
    """
    if system.state_dim == 2:
        return list(system.angle_indices)
    angle = system.angle_indices[0]
    return [0, 1, angle, *(i for i in range(2, system.state_dim) if i != angle)]


def representative(runs: list[RunData]) -> RunData:
    """The seed at the median of rollouts to success (then of wall time); lower seed on ties."""
    ordered = sorted(runs, key=lambda r: (r.to_success(), r.summary["wall_seconds"]))
    return ordered[(len(ordered) - 1) // 2]


def _rollout_figure(run: RunData, figures: Path) -> tuple[Path, str] | None:
    """The representative seed's first successful rollout (else its last one), thesis-style.

    Returns the figure and the rollout's kind, or ``None`` if the run has no rollout.
    """
    from simpilco.learners import plots
    from simpilco.learners.config import LearnerConfig
    from simpilco.runs import RunDirectory, RunDirectoryError
    from simpilco.systems import get_system

    try:
        directory = RunDirectory.open(run.path, LearnerConfig.from_dict)
        records = directory.load_rollouts()
    except RunDirectoryError:
        return None
    if not records:
        return None
    config = directory.config
    system = get_system(config.system, **config.system_overrides)
    first = run.summary["rollouts_to_success"]
    record = records[first - 1] if first is not None and first <= len(records) else records[-1]
    outcome = "success" if first is not None else "no success"
    title = (
        f"{run.system}, {run.learner}, seed {run.summary['seed']}: real rollout "
        f"{record.index + 1} of {len(records)} ({outcome})"
    )
    path = figures / f"{_slug(run.system)}_{run.learner}_seed{run.summary['seed']}.png"
    plots.iteration_figure(
        directory, system, record, coordinates=_thesis_coordinates(system), path=path, title=title
    )
    return path, record.kind


def _curves(runs: list[RunData], length: int) -> np.ndarray:
    """``(seeds, length)`` realised costs; a run that stopped holds its last cost."""
    costs = np.full((len(runs), length), np.nan)
    for i, run in enumerate(runs):
        values = [m["realised_cost"] for m in run.metrics]
        if values:
            costs[i, : len(values)] = values
            costs[i, len(values) :] = values[-1]
    return costs


def _learning_figure(system: str, by_learner: dict[str, list[RunData]], figures: Path) -> Path:
    from simpilco.learners import plots

    groups = {learner: runs for learner, runs in by_learner.items() if runs}
    length = max([len(r.metrics) for runs in groups.values() for r in runs] + [1])
    curves = {learner: _curves(runs, length) for learner, runs in groups.items()}
    return plots.learning_curves(
        figures / f"{_slug(system)}_learning_curves.png", curves, f"{system}: learning curves"
    )


# ---- markdown ------------------------------------------------------------------------------


def _thesis_table(system: str, by_learner: dict[str, list[RunData]]) -> list[str]:
    table = THESIS.get(system)
    lines = [
        "| | Number of iterations | Total used time |",
        "| --- | ---: | ---: |",
    ]
    for learner in sorted(LEARNERS, key=lambda name: name != "difference"):
        if table is not None and learner in table.rows:
            row = table.rows[learner]
            lines.append(
                f"| {_THESIS_NAMES[learner]} (thesis, one run) | {row.iterations} | "
                f"{row.seconds:.0f} s |"
            )
        runs = by_learner.get(learner, [])
        if runs:
            iterations = _median_iqr([r.iterations() for r in runs])
            wall = _median_iqr([r.summary["wall_seconds"] for r in runs], unit=" s")
            lines.append(
                f"| `{learner}` (here: median [IQR] of {len(runs)} seed"
                f"{'s' * (len(runs) != 1)}) | {iterations} | {wall} |"
            )
    if table is not None:
        lines += ["", f"Thesis numbers: {table.source}."]
    return lines


def _detail_table(by_learner: dict[str, list[RunData]]) -> list[str]:
    lines = [
        "| learner | runs | success within budget | real rollouts to success | "
        "real interaction (s) | wall (s) | GP training (s) | policy optimisation (s) | "
        "other (s) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for learner, runs in by_learner.items():
        if not runs:
            continue
        successes = sum(bool(r.summary["success"]) for r in runs)

        def med(key, runs=runs):
            return _median_iqr([r.summary[key] for r in runs])

        lines.append(
            f"| `{learner}` | {len(runs)} | {successes}/{len(runs)} "
            f"({100 * successes / len(runs):.0f} %) | "
            f"{_median_iqr([r.to_success() for r in runs])} | "
            f"{med('interaction_seconds')} | {med('wall_seconds')} | {med('gp_seconds')} | "
            f"{med('policy_seconds')} | {med('other_seconds')} |"
        )
    lines += [
        "",
        "Median [interquartile range] over seeds; rollout budget "
        + ", ".join(f"`{k}` {_budget(v)}" for k, v in by_learner.items() if v)
        + " real rollouts (initial ones included).",
    ]
    return lines


def targets(
    system: str, by_learner: dict[str, list[RunData]]
) -> list[tuple[str, str, bool | None]]:
    """The issues' targets for one configuration, as ``(target, measured, met)``.

    ``met`` is ``None`` where it cannot be measured (no ``pilco`` runs).
    """
    return (
        _pilco_targets(system, by_learner)
        + _thesis_targets(system, by_learner)
        + _residual_targets(system, by_learner)
    )


def _pilco_targets(
    system: str, by_learner: dict[str, list[RunData]]
) -> list[tuple[str, str, bool | None]]:
    """Issue 4: ``pilco``'s median real rollouts on PILCO's cart-pole, and success
    on every seed within a rollout budget on two thesis configurations."""
    runs = by_learner.get("pilco", [])
    if not runs:
        return []
    counts = [r.to_success() for r in runs]
    out = []
    if system in _PILCO_TARGETS:
        limit = _PILCO_TARGETS[system]
        median = quantile(counts, 0.5)
        out.append(
            (
                f"`pilco` median real rollouts to success <= {limit}",
                _number(median),
                bool(median <= limit),
            )
        )
    if system in _PILCO_BUDGET_SYSTEMS:
        limit = _PILCO_BUDGET_SYSTEMS[system]
        within = sum(c <= limit for c in counts)
        out.append(
            (
                f"`pilco` succeeds within {limit} real rollouts on every seed",
                f"{within} of {len(runs)} seeds",
                within == len(runs),
            )
        )
    return out


def _residual_targets(
    system: str, by_learner: dict[str, list[RunData]]
) -> list[tuple[str, str, bool | None]]:
    """Issue 7: ``residual`` needs at most ``difference``'s median real rollouts
    (strictly fewer where the simplified model has wrong parameters), with a
    success rate of at least 90 %."""
    ours, theirs = by_learner.get("residual", []), by_learner.get("difference", [])
    if not ours:
        return []
    rate = sum(bool(r.summary["success"]) for r in ours) / len(ours)
    out = [
        (
            f"`residual` success rate >= {_RESIDUAL_SUCCESS_RATE_TARGET:.0%}",
            f"{rate:.0%}",
            rate >= _RESIDUAL_SUCCESS_RATE_TARGET,
        )
    ]
    if theirs:
        strict = any(r.model_error for r in ours)
        a = quantile([r.to_success() for r in ours], 0.5)
        b = quantile([r.to_success() for r in theirs], 0.5)
        out.append(
            (
                f"`residual` median real rollouts to success {'<' if strict else '<='} "
                "`difference`'s",
                f"{_number(a)} vs {_number(b)}",
                bool(a < b) if strict else bool(a <= b and not math.isinf(a)),
            )
        )
    return out


def _thesis_targets(
    system: str, by_learner: dict[str, list[RunData]]
) -> list[tuple[str, str, bool | None]]:
    """Issue 5: ``difference`` against the thesis' own figures and against ``pilco``."""
    table = THESIS.get(system)
    ours = by_learner.get("difference", [])
    pilco = by_learner.get("pilco", [])
    if table is None or not ours:
        return []
    thesis = table.rows["difference"]
    iterations = quantile([r.iterations() for r in ours], 0.5)
    rate = sum(bool(r.summary["success"]) for r in ours) / len(ours)
    # A run without success has not learned the task: its time counts as infinite.
    wall = quantile(
        [r.summary["wall_seconds"] if r.summary["success"] else math.inf for r in ours], 0.5
    )
    out = [
        (
            f"`difference` median learning iterations <= {thesis.iterations} (thesis) "
            f"with >= {_SUCCESS_RATE_TARGET:.0%} success",
            f"median iterations: {_number(iterations)}; {rate:.0%} success",
            iterations <= thesis.iterations and rate >= _SUCCESS_RATE_TARGET,
        ),
    ]
    if pilco:
        a = quantile([r.to_success() for r in ours], 0.5)
        b = quantile([r.to_success() for r in pilco], 0.5)
        out.append(
            (
                "`difference` median real rollouts to success < `pilco`'s",
                f"{_number(a)} vs {_number(b)}",
                bool(a < b),
            )
        )
    else:
        out.append(
            ("`difference` median real rollouts to success < `pilco`'s", "no pilco runs", None)
        )
    out.append(
        (
            f"`difference` median wall time to success < {thesis.seconds:.0f} s (thesis)",
            _number(wall, " s"),
            bool(wall < thesis.seconds),
        )
    )
    return out


def _failures(by_learner: dict[str, list[RunData]]) -> list[str]:
    lines = []
    for learner, runs in by_learner.items():
        for run in runs:
            if run.summary["success"]:
                continue
            s = run.summary
            cost = math.nan if s["final_cost"] is None else s["final_cost"]
            lines.append(
                f"- `{learner}` seed {s['seed']}: {run.outcome} after {s['rollouts']} rollout(s), "
                f"{s['wall_seconds']:.0f} s; last realised cost {_number(cost)}"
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


def _machine_lines(settings: dict[str, Any] | None) -> list[str]:
    invocations = (settings or {}).get("invocations") or []
    if invocations:
        machine, note = invocations[-1]["machine"], "where the last command ran"
    else:
        from simpilco.benchmark.runner import machine_info

        machine, note = machine_info(), "where this report was written (no benchmark.json)"
    return [
        f"Machine ({note}): {machine['platform']}, {machine['cpu']}, "
        f"{machine['cpu_count']} CPUs; Python {machine['python']}, JAX {machine['jax']} "
        f"(jaxlib {machine['jaxlib']}, backend {machine['jax_backend']}), "
        f"NumPy {machine['numpy']}.",
        "",
        "Wall time is each run's own, from its `summary.json`: GP training, policy "
        "optimisation (CMA-ES included) and the rest (real rollouts, bookkeeping); process "
        "start and imports are not counted. JAX's persistent compilation cache "
        f"(`{machine.get('jax_compilation_cache', '?')}`) was on: runs after the first of a "
        "shape load its compiled programs.",
    ]


def _header(settings: dict[str, Any] | None, runs: list[RunData], planned: int | None) -> list[str]:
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

        lines += [
            f"Runs at once: {values('workers')} (a run's wall time was measured with that many "
            "runs sharing the machine). Per-run budgets: "
            f"{values('max_rollouts_pendulum')} real rollouts for pendulums, "
            f"{values('max_rollouts_cartpole')} for cart-poles, "
            f"{values('wall_budget', ' s')} of wall-clock time.",
            "",
        ]
    return lines + _machine_lines(settings) + [""]


def _targets_section(sections: dict[str, dict[str, list[RunData]]]) -> list[str]:
    rows, missed = [], []
    for system, by_learner in sections.items():
        for target, measured, met in targets(system, by_learner):
            verdict = {True: "yes", False: "**MISSED**", None: "not measured"}[met]
            rows.append(f"| {system} | {target} | {measured} | {verdict} |")
            if met is False:
                missed.append(f"- {system}: {target}; measured {measured}.")
    lines = ["## Targets", ""]
    if not rows:  # e.g. pilco alone: the issues set no target for it
        return lines + ["The issues' targets concern none of the learners run here.", ""]
    lines += ["| configuration | target | measured | met |", "| --- | --- | --- | --- |", *rows, ""]
    if missed:
        return lines + [f"Missed targets ({len(missed)}):", "", *missed, ""]
    return lines + ["Every target measured here is met.", ""]


def _representative_section(
    system: str, learner: str, runs: list[RunData], figures: Path, written: list[Path]
) -> list[str]:
    """The representative seed's figure and its caption (the figure is added to ``written``)."""
    run = representative(runs)
    drawn = _rollout_figure(run, figures)
    if drawn is None:
        return []
    figure, kind = drawn
    written.append(figure)
    seed = run.summary["seed"]
    if kind == "policy":
        shown = "real rollout against the GP's predicted mean and 2σ band"
    else:
        policy = {"initial": "the CMA-ES policy found on the simplified model"}.get(kind, kind)
        shown = f"real rollout of {policy} (no GP prediction before it)"
    if learner == "difference":
        shown += "; dashed: the simplified-model reference"
    return [
        f"Representative `{learner}` run (seed {seed}, the median of rollouts to success), "
        f"as the thesis' Figures 4.2-4.8: {shown}; control; per-step cost.",
        "",
        f"![{learner} {system} seed {seed}](figures/{figure.name})",
        "",
    ]


def write_report(out: str | Path) -> list[Path]:
    """Write ``results.csv``, ``report.md`` and ``figures/*.png`` under ``out``; returns them."""
    out = Path(out)
    settings = _read_json(out / "benchmark.json")
    settings = settings if isinstance(settings, dict) else None
    runs = collect(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written = [write_csv(out / "results.csv", runs, out)]
    finished = [r for r in runs if r.complete]
    sections: dict[str, dict[str, list[RunData]]] = {}
    for run in finished:
        sections.setdefault(run.system, {}).setdefault(run.learner, [])
        sections[run.system][run.learner].append(run)
    planned = None
    if settings:
        suite = SUITES.get(settings.get("suite", ""))
        if suite is not None:
            systems = settings.get("systems", suite.systems)
            planned = len(systems) * len(settings["learners"]) * settings["seeds"]
    lines = _header(settings, runs, planned) + _targets_section(sections)
    for system, by_learner in sections.items():
        lines += [f"## {system}", "", *_thesis_table(system, by_learner), ""]
        lines += [*_detail_table(by_learner), ""]
        curve = _learning_figure(system, by_learner, figures)
        written.append(curve)
        lines += [
            f"![learning curves, {system}](figures/{curve.name})",
            "",
            "Realised cost of each real rollout: median over seeds, band from the first to "
            "the third quartile; a run that stopped (at success or a budget) holds its last cost.",
            "",
        ]
        for learner, group in by_learner.items():
            lines += _representative_section(system, learner, group, figures, written)
        failures = _failures(by_learner)
        if failures:
            lines += ["Runs without success:", "", *failures, ""]
    notes = out / "notes.md"
    if notes.is_file():
        lines += ["## Notes", "", notes.read_text().strip(), ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return [report, *written]
