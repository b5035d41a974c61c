"""Export a learned policy to a small self-contained file for a robot's control loop.

``simpilco export RUN --out policy.npz`` writes one ``.npz`` holding the
formula's name (``simpilco.rbf-sin-squash/1``) and its parameters:

==================  ========  ===================================================
key                 shape     meaning
==================  ========  ===================================================
``formula``         ()        ``"simpilco.rbf-sin-squash/1"``
``centres``         (N, P)    RBF centres in feature space
``weights``         (F, N)    ``beta_a = (K_a + s_n^2 I)^{-1} t_a``, precomputed
``log_lengthscales``(F, P)    per-control log-lengthscales
``targets``         (N, F)    pseudo-targets (the trained parameters; informative)
``u_max``           ()        control bound of the sine squashing
``state_dim``       ()        D
``angle_indices``   (A,)      state coordinates that are angles
``signal_std``      ()        policy GP signal std (1)
``system``          ()        the system's name; ``run``, ``rollout``: its origin
==================  ========  ===================================================

:mod:`simpilco.deploy.numpy_policy` evaluates it with NumPy alone (see the
formula there); :data:`EVALUATOR` is that file's path.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from simpilco.engine import RBFParams, RBFPolicy
from simpilco.engine.policies import RBF_SIGNAL_STD
from simpilco.engine.trig import feature_indices
from simpilco.errors import ConfigError
from simpilco.learners.config import LearnerConfig
from simpilco.runs import RunDirectory, RunDirectoryError

__all__ = ["EVALUATOR", "FORMULA", "export_policy", "export_run", "run_policy"]

FORMULA = "simpilco.rbf-sin-squash/1"
"""Name of the formula of :class:`~simpilco.engine.RBFPolicy` (sine-squashed RBF network)."""

EVALUATOR = Path(__file__).parent / "deploy" / "numpy_policy.py"
"""The standalone NumPy evaluator (copy it to the robot)."""


def export_policy(
    policy: RBFPolicy, params: RBFParams, path: str | os.PathLike, **metadata: str | int
) -> Path:
    """Write ``policy`` with ``params`` to ``path`` (``.npz``; see the module docstring).

    ``metadata`` (strings or integers: ``system``, ``run``, ``rollout``) is stored alongside.
    """
    prepared = jax.jit(policy.prepare)(params)  # targets replaced by the weights beta, (N, F)
    path = Path(path)
    arrays = {
        "formula": np.array(FORMULA),
        "centres": np.asarray(params.centres, dtype=float),
        "weights": np.asarray(prepared.targets, dtype=float).T,
        "log_lengthscales": np.asarray(params.log_lengthscales, dtype=float),
        "targets": np.asarray(params.targets, dtype=float),
        "u_max": np.array(float(policy.u_max)),
        "state_dim": np.array(int(policy.state_dim)),
        "angle_indices": np.array(policy.angle_indices, dtype=int),
        "signal_std": np.array(RBF_SIGNAL_STD),
        **{k: np.array(v) for k, v in metadata.items()},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def run_policy(run: RunDirectory, system, rollout: int | None = None):
    """The policy a run ran on the real system at ``rollout`` (default: its last one).

    Returns:
        ``(policy, params, index)``: the :class:`RBFPolicy`, its parameters and
        the rollout index they produced.

    Raises:
        ConfigError: no such rollout, or it ran random controls.
    """
    records = run.load_rollouts()
    runs = [r for r in records if r.kind in ("policy", "initial")]
    if not runs:
        raise ConfigError(f"{run.path} has no rollout of a learned policy to export yet")
    if rollout is None:
        record = runs[-1]
    else:
        matches = [r for r in records if r.index == rollout]
        if not matches or matches[0].kind not in ("policy", "initial"):
            choices = ", ".join(str(r.index) for r in runs)
            raise ConfigError(f"--rollout must be one of {choices} (rollouts of a policy)")
        record = matches[0]
    angles = tuple(system.angle_indices)
    P = len(feature_indices(system.state_dim, angles))
    F = system.control_dim
    if record.kind == "policy":
        stored = run.load_arrays(record.policy_file)
        params = RBFParams(*(jnp.asarray(stored[name]) for name in RBFParams._fields))
    else:
        theta = np.asarray(run.load_arrays("reference.npz")["theta"], dtype=float)
        N, rem = divmod(theta.size - F * P, P + F)
        if rem or N < 1:
            raise RunDirectoryError(f"reference.npz of {run.path} does not fit D, F = {P}, {F}")
        template = RBFParams(jnp.zeros((N, P)), jnp.zeros((N, F)), jnp.zeros((F, P)))
        params = ravel_pytree(template)[1](jnp.asarray(theta))
    policy = RBFPolicy.for_system(system, int(params.centres.shape[0]))
    return policy, params, record.index


def export_run(
    path: str | os.PathLike, out: str | os.PathLike, rollout: int | None = None
) -> tuple[Path, int]:
    """Export the policy of a run directory; returns the file and the rollout it ran."""
    from simpilco.systems import get_system

    run = RunDirectory.open(path, LearnerConfig.from_dict)
    system = get_system(run.config.system, **run.config.system_overrides)
    policy, params, index = run_policy(run, system, rollout)
    written = export_policy(
        policy, params, out, system=system.name, run=str(Path(path).resolve()), rollout=index
    )
    return written, index
