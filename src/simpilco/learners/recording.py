"""What the loop writes of each real rollout and reads back of the policies it saved.

A real rollout is written to the run directory (:mod:`simpilco.runs`) the
moment it returns, before the learner does anything else with it; its
``metrics.jsonl`` line follows. A resumed run reads its last policy and its
last GP optimum back from the policy files.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import jax.numpy as jnp
import numpy as np

from simpilco.engine import GPHyperparameters, RBFParams
from simpilco.learners.context import LearningContext
from simpilco.learners.model_fit import observation_noise
from simpilco.runs import RolloutRecord, RunDirectory

__all__ = [
    "band_coverage",
    "coverage_metrics",
    "last_gp_optimum",
    "latest_policy_params",
    "metrics_line",
    "predicted_observation",
    "record_real_rollout",
    "stored_gp_optimum",
    "stored_policy_params",
]


def record_real_rollout(
    ctx: LearningContext,
    index: int,
    kind: str,
    act: Callable[[np.ndarray], np.ndarray] | None,
    policy_file: str,
) -> RolloutRecord:
    """Run rollout ``index`` on the real system and write it to the run directory.

    ``act`` maps a state to a control; ``None`` draws uniform random
    controls in ``[-u_max, u_max]`` (seeded by the rollout's index). A
    rollout that leaves the physical bounds or is not finite is kept,
    marked failed, and excluded from GP training.
    """
    system = ctx.system
    seed = ctx.seed(index, "rollout")
    if act is None:
        rng = np.random.default_rng(ctx.seed(index, "random-controls"))
        u_max, F = system.u_max, system.control_dim

        def act(_state):
            return rng.uniform(-u_max, u_max, F)

    ctx.reporter.begin(f"rollout {index}: running on the real system")
    rollout = system.real_rollout(act, seed=seed)
    ctx.reporter.end()
    failed = not system.in_bounds(rollout.states)
    record = RolloutRecord(
        index,
        np.asarray(rollout.states),
        np.asarray(rollout.controls),
        np.asarray(rollout.times),
        kind,
        policy_file,
        failed,
        seed,
    )
    path = ctx.run.save_rollout(record)
    if failed:
        warnings.warn(
            f"rollout {index} left the physical bounds or is not finite; kept in {path} "
            f"but excluded from GP training",
            RuntimeWarning,
            stacklevel=3,
        )
    return record


def metrics_line(
    ctx: LearningContext,
    record: RolloutRecord,
    n_initial: int,
    other_seconds: float,
    first_metrics: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``metrics.jsonl`` line of a rollout: its outcome and where its time went.

    ``first_metrics`` (for an initial rollout: its policy's search) and
    ``extra`` (a learning iteration's own entries) are added to it.
    """
    system = ctx.system
    per_step = system.cost_of(record.states)
    line = {
        "rollout": record.index,
        "iteration": max(0, record.index - n_initial + 1),
        "kind": record.kind,
        "seed": record.seed,
        "failed": record.failed,
        "success": (not record.failed) and system.is_success(record.to_rollout()),
        "realised_cost": float(np.nansum(per_step[1:])),
        "interaction_seconds": float(record.times[-1] - record.times[0]),
    }
    if record.kind == "initial":
        line.update(first_metrics or {})
    line.update(extra or {})
    line.setdefault("seconds_gp", 0.0)
    line.setdefault("seconds_policy", 0.0)
    line["seconds_other"] = max(0.0, other_seconds)
    return line


def band_coverage(states, means, covs, noise_variance=None, width: float = 2.0) -> float | None:
    """Share of the real states inside the predicted ``width``-sigma band, over the steps
    ``t = 1..H`` and the state coordinates ``i``:

    .. math::  \\frac{1}{H D} \\sum_{t=1}^{H} \\sum_{i=1}^{D}
               \\mathbf{1}\\big[|x_{t,i} - m_{t,i}| \\le w \\sqrt{S_{t,ii} + \\sigma_i^2}\\big].

    ``m_t, S_t`` are the predicted moments of the latent state, as the engine
    propagates them (PILCO's: no noise added). A recorded state is an observation
    of it, ``x_t = z_t + epsilon``; with ``noise_variance`` (``sigma^2``, ``(D,)``,
    the observation noise the model assumes:
    :func:`~simpilco.learners.model_fit.observation_noise`) the band is that of the
    observation, ``N(m_t, S_t + diag(sigma^2))``; without it (``None``), the latent band.

    A calibrated Gaussian prediction puts about 95.4 % of the states inside the
    2-sigma band; an overconfident one fewer. Non-finite states (a failed rollout's
    padding) are left out; ``None`` when none is left.
    """
    x = np.asarray(states, dtype=float)[1:]
    m = np.asarray(means, dtype=float)[1 : len(x) + 1]
    var = np.diagonal(np.asarray(covs, dtype=float), axis1=-2, axis2=-1)[1 : len(x) + 1]
    if noise_variance is not None:
        var = var + np.asarray(noise_variance, dtype=float)
    seen = np.isfinite(x)
    if not seen.any():
        return None
    inside = np.abs(x - m) <= width * np.sqrt(np.maximum(var, 0))
    return float(inside[seen].mean())


def coverage_metrics(
    record: RolloutRecord, means, covs, hyper: GPHyperparameters
) -> dict[str, float | None]:
    """The ``metrics.jsonl`` entries of the policy rollout ``record`` on the prediction
    ``means``, ``covs`` made for it by a model whose GP has hyperparameters ``hyper``:
    ``coverage_2sigma``, the :func:`band_coverage` of an observation, and
    ``coverage_2sigma_latent``, of the latent state."""
    states = record.states
    return {
        "coverage_2sigma": band_coverage(states, means, covs, observation_noise(hyper)),
        "coverage_2sigma_latent": band_coverage(states, means, covs),
    }


def stored_gp_optimum(stored: Mapping[str, np.ndarray]) -> GPHyperparameters | None:
    """The GP optimum saved in a policy file's arrays (``None``: a file written before
    the optimum was kept)."""
    names = ["gp_" + f for f in GPHyperparameters._fields]
    if not all(name in stored for name in names):
        return None
    return GPHyperparameters(*(jnp.asarray(stored[name]) for name in names))


def predicted_observation(stored: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(means, variances)``, each ``(H + 1, D)``: the prediction saved in a policy file
    for a recorded state, the latent moments ``m_t``, ``diag S_t`` plus the observation
    noise of the GP it was optimised on (:func:`~simpilco.learners.model_fit.observation_noise`;
    none added for a file without the GP optimum)."""
    variances = np.diagonal(np.asarray(stored["predicted_covs"]), axis1=-2, axis2=-1)
    hyper = stored_gp_optimum(stored)
    if hyper is not None:
        variances = variances + observation_noise(hyper)
    return np.asarray(stored["predicted_means"]), variances


def last_gp_optimum(run: RunDirectory, records: list[RolloutRecord]) -> GPHyperparameters | None:
    """The GP optimum of the last policy, saved with it before it ran (``None``: no
    policy yet, or one written before the optimum was kept)."""
    for record in reversed(records):
        if record.kind == "policy":
            return stored_gp_optimum(run.load_arrays(record.policy_file))
    return None


def latest_policy_params(run: RunDirectory, records: list[RolloutRecord], initial: RBFParams):
    """Parameters of the last optimised policy that ran, else ``initial``."""
    for record in reversed(records):
        if record.kind == "policy":
            return stored_policy_params(run, record)
    return initial


def stored_policy_params(run: RunDirectory, record: RolloutRecord) -> RBFParams:
    """Parameters of the optimised policy that made ``record`` (kind ``"policy"``)."""
    stored = run.load_arrays(record.policy_file)
    return RBFParams(*(jnp.asarray(stored[name]) for name in RBFParams._fields))
