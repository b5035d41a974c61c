"""Acceptance targets of the suites, as data the report renders.

A target names a learner, the configuration it applies to (``None``: every
configuration) and a bound; checked against the finished runs of one
configuration (learner -> its runs, one per seed) it gives a
:class:`TargetCheck` row, or nothing where it does not apply (no runs of its
learner). :data:`TARGETS` are the project's own: ``pilco`` against published
PILCO results, ``difference`` against the thesis' tables (:data:`THESIS`),
``residual``'s own bounds on rollouts and success, and ``pilco``, ``residual``
against ``difference``.

Medians are over seeds with a run without success counted as ``inf``
(:func:`~simpilco.experiments.statistics.quantile`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

from simpilco.experiments.collect import RunData
from simpilco.experiments.statistics import format_number, quantile
from simpilco.experiments.suite import SUITES, THESIS

__all__ = [
    "TARGETS",
    "AllSeedsWithin",
    "FewerRollouts",
    "MedianIterationsAtMost",
    "MedianRolloutsAtMost",
    "MedianWallTimeBelow",
    "SuccessRateAtLeast",
    "Target",
    "TargetCheck",
    "check_targets",
]

Groups = Mapping[str, Sequence[RunData]]
"""One configuration's finished runs: learner -> its runs."""


class TargetCheck(NamedTuple):
    """One row of the report's targets table.

    Attributes:
        target: the target, in words.
        measured: what the runs reached, in words.
        met: whether they met it; ``None`` where it could not be measured.
    """

    target: str
    measured: str
    met: bool | None


class Target(Protocol):
    """A target the report checks on each configuration it applies to."""

    @property
    def system(self) -> str | None:
        """The configuration it applies to; ``None`` for every one."""
        ...

    def check(self, runs: Groups) -> TargetCheck | None:
        """The row for one configuration's runs; ``None`` where it does not apply."""
        ...


def _rate(runs: Sequence[RunData]) -> float:
    return sum(r.summary.success for r in runs) / len(runs)


def _median_rollouts(runs: Sequence[RunData]) -> float:
    return quantile([r.to_success() for r in runs], 0.5)


@dataclass(frozen=True)
class MedianRolloutsAtMost:
    """Median real rollouts to success :math:`\\le` ``limit``."""

    learner: str
    system: str | None
    limit: int

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours = runs.get(self.learner, [])
        if not ours:
            return None
        median = _median_rollouts(ours)
        return TargetCheck(
            f"`{self.learner}` median real rollouts to success <= {self.limit}",
            format_number(median),
            bool(median <= self.limit),
        )


@dataclass(frozen=True)
class AllSeedsWithin:
    """Success within ``limit`` real rollouts on every seed."""

    learner: str
    system: str | None
    limit: int

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours = runs.get(self.learner, [])
        if not ours:
            return None
        within = sum(r.to_success() <= self.limit for r in ours)
        return TargetCheck(
            f"`{self.learner}` succeeds within {self.limit} real rollouts on every seed",
            f"{within} of {len(ours)} seeds",
            within == len(ours),
        )


@dataclass(frozen=True)
class MedianIterationsAtMost:
    """Median learning iterations :math:`\\le` ``limit`` (from ``source``) with a success
    rate of at least ``success_rate``."""

    learner: str
    system: str | None
    limit: int
    success_rate: float
    source: str

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours = runs.get(self.learner, [])
        if not ours:
            return None
        iterations = quantile([r.iterations() for r in ours], 0.5)
        rate = _rate(ours)
        return TargetCheck(
            f"`{self.learner}` median learning iterations <= {self.limit} ({self.source}) "
            f"with >= {self.success_rate:.0%} success",
            f"median iterations: {format_number(iterations)}; {rate:.0%} success",
            iterations <= self.limit and rate >= self.success_rate,
        )


@dataclass(frozen=True)
class MedianWallTimeBelow:
    """Median wall time to success :math:`<` ``seconds`` (from ``source``); a run without
    success has not learned the task, its time counts as infinite."""

    learner: str
    system: str | None
    seconds: float
    source: str

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours = runs.get(self.learner, [])
        if not ours:
            return None
        wall = quantile(
            [r.summary.wall_seconds if r.summary.success else math.inf for r in ours], 0.5
        )
        return TargetCheck(
            f"`{self.learner}` median wall time to success < {self.seconds:.0f} s ({self.source})",
            format_number(wall, " s"),
            bool(wall < self.seconds),
        )


@dataclass(frozen=True)
class SuccessRateAtLeast:
    """Share of seeds with a success :math:`\\ge` ``rate``."""

    learner: str
    system: str | None
    rate: float

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours = runs.get(self.learner, [])
        if not ours:
            return None
        rate = _rate(ours)
        return TargetCheck(
            f"`{self.learner}` success rate >= {self.rate:.0%}", f"{rate:.0%}", rate >= self.rate
        )


@dataclass(frozen=True)
class FewerRollouts:
    """Median real rollouts to success below ``other``'s.

    Attributes:
        strict_on_mismatch_only: ``<`` only where the simplified model has wrong
            parameters; elsewhere ``<=``, and a median of no success never meets
            it. Otherwise ``<`` everywhere.
        unmeasured_without_other: without runs of ``other``, a row "not
            measured" (else no row).
    """

    learner: str
    other: str
    system: str | None
    strict_on_mismatch_only: bool = False
    unmeasured_without_other: bool = True

    def check(self, runs: Groups) -> TargetCheck | None:
        """See :class:`Target`."""
        ours, theirs = runs.get(self.learner, []), runs.get(self.other, [])
        if not ours:
            return None
        strict = not self.strict_on_mismatch_only or any(r.model_error for r in ours)
        target = (
            f"`{self.learner}` median real rollouts to success {'<' if strict else '<='} "
            f"`{self.other}`'s"
        )
        if not theirs:
            if self.unmeasured_without_other:
                return TargetCheck(target, f"no {self.other} runs", None)
            return None
        a, b = _median_rollouts(ours), _median_rollouts(theirs)
        met = bool(a < b) if strict else bool(a <= b and not math.isinf(a))
        return TargetCheck(target, f"{format_number(a)} vs {format_number(b)}", met)


def check_targets(targets: Sequence[Target], system: str, runs: Groups) -> list[TargetCheck]:
    """The rows of every target that applies to ``system``, in the order given."""
    rows = []
    for target in targets:
        if target.system in (None, system):
            row = target.check(runs)
            if row is not None:
                rows.append(row)
    return rows


def _thesis_targets() -> list[Target]:
    """``difference`` against the thesis' own figures and against ``pilco``."""
    targets: list[Target] = []
    for system, table in THESIS.items():
        row = table.rows["difference"]
        targets += [
            MedianIterationsAtMost("difference", system, row.iterations, 0.8, "thesis"),
            FewerRollouts("difference", "pilco", system),
            MedianWallTimeBelow("difference", system, row.seconds, "thesis"),
        ]
    return targets


def _residual_targets() -> list[Target]:
    """``residual``: on every thesis and mismatch configuration a median of at most 2 real
    rollouts to success and at least 95 % success; on the user systems at least 90 %."""
    targets: list[Target] = []
    for system in (*SUITES["thesis"].systems, *SUITES["mismatch"].systems):
        targets += [
            MedianRolloutsAtMost("residual", system, 2),
            SuccessRateAtLeast("residual", system, 0.95),
        ]
    return targets + [SuccessRateAtLeast("residual", s, 0.9) for s in SUITES["user"].systems]


TARGETS: tuple[Target, ...] = (
    # pilco against published PILCO results, and within a budget on two thesis configurations
    MedianRolloutsAtMost("pilco", "cartpole", 8),
    AllSeedsWithin("pilco", "pendulum-spring/k100", 15),
    AllSeedsWithin("pilco", "cartpole-band/k25", 15),
    *_thesis_targets(),
    *_residual_targets(),
    # residual at least as good as difference, strictly better on a wrong simplified model
    FewerRollouts(
        "residual",
        "difference",
        None,
        strict_on_mismatch_only=True,
        unmeasured_without_other=False,
    ),
)
"""The targets the report checks unless it is given others."""
