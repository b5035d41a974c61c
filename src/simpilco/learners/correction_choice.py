"""Which correction ``residual`` fits: the force alone, or the force and the model's scales.

A force where the control acts (:mod:`simpilco.learners.correction`) expresses a band, a
spring or friction on the actuated coordinates; a wrong mass or length changes every
coordinate's acceleration and needs the simplified model's scales refitted too. Which of
the two a system's error is, the data tell. Each fit leaves a share of the uncorrected
one-step error variance,

.. math::  u = \\frac 1 D \\sum_{i=1}^D \\Big(\\frac{\\sigma_i^{after}}{\\sigma_i^{before}}\\Big)^2,

``sigma^before`` the spread of ``x_{t+1} - f_0(x_t, u_t)``, ``sigma^after`` that of
``x_{t+1} - f_W(x_t, u_t)``. With ``correction = "auto"`` (the default) a system that names
its masses and lengths gets both fits, and the scales are kept when they leave at most
:data:`AUTO_SHARE` of what the force alone leaves, ``u_parameters <= 0.5 u_force``; a system
that names none gets the force.

The scales cost little to fit, but where they explain nothing they still move, and every
later search differs. Replayed on the data of every learned iteration of the 20-seed sweeps
(``perf/correction_share.py``): on ``cartpole-band/k50`` and ``k25``, whose simplified masses
and length are right, the refit left ``u_parameters / u_force = 0.96-1.01`` (73 iterations),
on ``k50`` with the masses moved to 0.43-0.49 kg (real 0.5); forced on by ``"parameters"``,
``k50``'s seeds 0-6 needed 7, 2, 2, 5, 3, 4 and 6 real rollouts against 4, 2, 3, 3, 3, 3 and
2 with the force alone. On ``cartpole-mismatch/k25`` (simplified masses 0.65 and 0.375 kg,
length 0.625 m; real 0.5 each) the ratio was 0.12-0.37 (93 iterations of the force's and the
refit's sweeps), the fitted values 0.41-0.52 kg and 0.50-0.51 m, and the refit's 20 runs
needed a median of 2 real rollouts against 4. ``"force"`` and ``"parameters"`` fit one of the
two whatever the data say.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from simpilco.learners.correction import (
    SPREAD_FLOOR,
    Correction,
    declared_scales,
    fit_correction,
)

__all__ = ["AUTO_SHARE", "CorrectionChoice", "fit_chosen_correction", "unexplained_share"]

AUTO_SHARE = 0.5
"""``auto`` keeps the scales when they leave at most this share of what the force leaves."""


class CorrectionChoice(NamedTuple):
    """What ``correction`` fitted and kept (a ``metrics.jsonl`` entry).

    Attributes:
        chosen: ``"force"`` or ``"parameters"``.
        unexplained_force: ``u`` of the force alone (``None``: not fitted).
        unexplained_parameters: ``u`` of the force with the scales (``None``: not fitted).
    """

    chosen: str
    unexplained_force: float | None
    unexplained_parameters: float | None


def unexplained_share(correction: Correction) -> float:
    """``u`` of the module docstring: the share of the uncorrected error variance left (a
    coordinate the simplified model gets exactly, spread below ``SPREAD_FLOOR``, as the fit
    scales it)."""
    before = np.maximum(correction.error_std_before, SPREAD_FLOOR)
    return float(np.mean((correction.error_std_after / before) ** 2))


def fit_chosen_correction(
    system,
    trajectories: Sequence[tuple[np.ndarray, np.ndarray]],
    correction: str,
    held: bool = False,
) -> tuple[Correction, CorrectionChoice]:
    """The fit that ``correction`` (``"auto"``, ``"force"`` or ``"parameters"``) asks for on
    ``trajectories``, and the record of the choice.

    Raises:
        ConfigError: ``"parameters"`` on a system that names no scales.
    """
    force = None
    if correction != "parameters":
        force = fit_correction(system, trajectories, held=held)
        if correction == "force" or not declared_scales(system):
            return force, CorrectionChoice("force", unexplained_share(force), None)
    scaled = fit_correction(system, trajectories, held=held, calibrate=True)
    left = unexplained_share(scaled)
    if force is None:
        return scaled, CorrectionChoice("parameters", None, left)
    left_by_force = unexplained_share(force)
    if left <= AUTO_SHARE * left_by_force:
        return scaled, CorrectionChoice("parameters", left_by_force, left)
    return force, CorrectionChoice("force", left_by_force, left)
