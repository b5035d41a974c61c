"""Statistics over seeds, and how the report writes them.

A run without success counts as needing infinitely many rollouts: a
median or quartile that falls on such runs is ``inf`` (shown as "no
success"), never the median of the successful seeds alone.
"""

from __future__ import annotations

import math

__all__ = ["format_number", "median_iqr", "quantile", "success_interval"]


def quantile(values: list[float], q: float) -> float:
    """Linear-interpolation quantile that keeps ``inf`` (a run without success) as ``inf``.

    With the values sorted, :math:`v_{(0)} \\le \\dots \\le v_{(n-1)}`, and
    :math:`p = q (n - 1)`: :math:`v_{(\\lfloor p \\rfloor)} + (v_{(\\lceil p \\rceil)}
    - v_{(\\lfloor p \\rfloor)}) (p - \\lfloor p \\rfloor)`, and ``inf`` whenever
    :math:`v_{(\\lceil p \\rceil)}` is.
    """
    if not values:
        return math.nan
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low, high = math.floor(position), math.ceil(position)
    if math.isinf(ordered[high]):
        return math.inf
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def format_number(value: float, unit: str = "") -> str:
    """``value`` for a table; ``inf`` (a run that stopped without success, by
    its rollout or its wall-clock budget) reads "no success"."""
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "no success"
    text = f"{value:.0f}" if abs(value) >= 10 or value == int(value) else f"{value:.1f}"
    return text + unit


def median_iqr(values: list[float], unit: str = "") -> str:
    """``median [first quartile, third quartile]`` (the median alone for one value)."""
    if not values:
        return "–"
    median = format_number(quantile(values, 0.5), unit)
    if len(values) == 1:
        return median
    low, high = (format_number(quantile(values, q), unit) for q in (0.25, 0.75))
    return f"{median} [{low}, {high}]"


_Z95 = 1.959963984540054
"""The standard normal's 97.5 % quantile: a two-sided 95 % interval."""


def success_interval(successes: int, runs: int, z: float = _Z95) -> tuple[float, float]:
    r"""Wilson's score interval (95 % by default) for a success rate of ``successes`` in ``runs``.

    With :math:`\hat p = k / n`:

    .. math::  \frac{\hat p + z^2 / 2n \pm z \sqrt{\hat p (1 - \hat p) / n + z^2 / 4n^2}}
               {1 + z^2 / n}.

    Unlike :math:`\hat p \pm z \sqrt{\hat p (1 - \hat p) / n}` it stays inside
    ``[0, 1]`` and is not empty at 0 or ``n`` successes (20 of 20: 0.839 to 1).
    """
    if runs < 1 or not 0 <= successes <= runs:
        raise ValueError(f"need 0 <= successes <= runs and runs >= 1, got {successes}/{runs}")
    p = successes / runs
    scale = 1 + z * z / runs
    centre = (p + z * z / (2 * runs)) / scale
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / scale
    return max(centre - half, 0.0), min(centre + half, 1.0)
