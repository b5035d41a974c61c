"""Do refitted masses and lengths of the simplified model carry over? Prints JSON.

For each run directory (of any learner, on a built-in system), the first
recorded real rollout is fitted twice by
:func:`~simpilco.learners.correction.fit_correction`: the force alone
(``correction = "force"``) and the force with the model's physical scales
(``"parameters"``). Each fit is judged on the run's second rollout: the
spread of its one-step errors per state coordinate, beside the uncorrected
model's, and the parameters the calibration found beside the real system's.

Usage::

    .venv/bin/python perf/calibration.py bench/mismatch/runs/residual/cartpole-mismatch/k25/seed0
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _output import print_results

from simpilco.learners.correction import CorrectedSystem, fit_correction
from simpilco.runs import read_run
from simpilco.systems import get_system


def _spread(step, trajectory) -> list[float]:
    states, controls = trajectory
    predicted = np.asarray(jax.vmap(step)(jnp.asarray(states[:-1]), jnp.asarray(controls)))
    return np.std(states[1:] - predicted, axis=0).round(4).tolist()


def compare(run: Path) -> dict:
    """Error spreads on the second rollout of fits to the first, and the scales found."""
    record = read_run(run)
    system = get_system(record.learner["system"], **record.learner.get("system_overrides", {}))
    fitted_on, judged_on = (r.trajectory for r in record.rollouts()[:2])
    force = fit_correction(system, [fitted_on])
    both = fit_correction(system, [fitted_on], calibrate=True)
    return {
        "run": str(run),
        "system": system.name,
        "state": list(system.state_names),
        "uncorrected": _spread(system.simplified_step, judged_on),
        "force": _spread(CorrectedSystem(system, force.weights).simplified_step, judged_on),
        "parameters": _spread(
            CorrectedSystem(system, both.weights, log_scales=both.log_scales).simplified_step,
            judged_on,
        ),
        "fitted": {name: round(value, 4) for name, value in both.parameters},
        "simplified": dict(zip(system.scale_parameters, system.scale_values, strict=True)),
        "real": {name: getattr(system.config, name) for name in system.scale_parameters},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args()
    print_results({"runs": [compare(run) for run in args.runs]})


if __name__ == "__main__":
    main()
