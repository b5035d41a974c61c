"""Run the real system and the simplified model from the same start, same controls.

This is what ``simpilco simulate`` shows: the gap between the two is what a
GP has to learn. Both start from one draw ``x0`` of the initial-state
distribution and receive the same controls. ``zero`` and ``random`` (uniform
in ``±u_max``, held per period) are open-loop; ``swing`` is an energy-pumping
feedback on the real system's observations whose recorded controls are then
replayed on the simplified model. The real trajectory is the observed one
(with measurement noise), the simplified one is exact.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from simpilco.errors import ConfigError

if TYPE_CHECKING:
    from simpilco.systems.system import System

__all__ = ["POLICIES", "SideBySide", "plot_side_by_side", "side_by_side"]

POLICIES = ("swing", "random", "zero")
"""Open-loop control sequences :func:`side_by_side` knows."""


@dataclass(frozen=True, eq=False)
class SideBySide:
    """Real (observed) and simplified trajectories under the same controls.

    Attributes:
        system: name of the system.
        times: (H+1,) s.  controls: (H, F) applied controls.
        real: (H+1, D) observed real states.  simplified: (H+1, D) model states.
        x0: (D,) true initial state of both.
    """

    system: str
    times: np.ndarray
    controls: np.ndarray
    real: np.ndarray
    simplified: np.ndarray
    x0: np.ndarray

    def to_npz(self, path: str | os.PathLike) -> None:
        """Write every field to exactly ``path`` (``.npz``)."""
        with open(path, "wb") as fh:
            np.savez(
                fh,
                system=np.array(self.system),
                times=self.times,
                controls=self.controls,
                real_states=self.real,
                simplified_states=self.simplified,
                x0=self.x0,
            )


def side_by_side(system: System, policy: str, seed: int) -> SideBySide:
    """Run both models; ``seed`` fixes ``x0``, the random controls and the noise."""
    if policy not in POLICIES:
        raise ConfigError(f"policy must be one of {', '.join(POLICIES)}, got {policy!r}")
    own, noise = np.random.SeedSequence(seed).generate_state(2)
    rng = np.random.default_rng(int(own))
    x0 = system.sample_initial_state(rng)
    if policy == "swing":

        def control(obs):
            return system.physics.swing(obs, system.config)

    else:
        shape = (system.horizon, system.control_dim)
        zero = policy == "zero"
        steps = iter(np.zeros(shape) if zero else rng.uniform(-system.u_max, system.u_max, shape))

        def control(_obs):
            return next(steps)

    real = system.real_rollout(control, seed=int(noise), x0=x0)
    model = np.asarray(system.simplified_trajectory(x0, real.controls))
    return SideBySide(system.name, real.times, real.controls, real.states, model, x0)


def plot_side_by_side(result: SideBySide, system: System, path: str | os.PathLike) -> None:
    """One panel per state coordinate (real vs simplified) and one for the control."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = (*system.state_names, *system.control_names)
    fig = Figure(figsize=(8.0, 1.9 * len(names)), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(names), 1, sharex=True)
    for i, ax in enumerate(axes[: system.state_dim]):
        ax.plot(result.times, result.real[:, i], "o-", ms=2.5, label="real (observed)")
        ax.plot(result.times, result.simplified[:, i], "--", label="simplified model")
        ax.set_ylabel(names[i])
        if i in system.angle_indices:  # the upright target, either way round
            for level in (-np.pi, np.pi):
                ax.axhline(level, color="0.6", lw=0.8, ls=":")
    for j, ax in enumerate(axes[system.state_dim :]):
        u = result.controls[:, j]
        ax.step(result.times, np.append(u, u[-1]), where="post", color="k")
        ax.set_ylabel(names[system.state_dim + j])
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(f"{result.system}: real system vs simplified model (k = 0)")
    axes[-1].set_xlabel("time [s]")
    fig.savefig(path)
