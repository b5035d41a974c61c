"""Rollouts of a system's real version under uniformly random controls, for the tests that fit a
model to real data (PILCO's first rollouts are of this kind)."""

from __future__ import annotations

import numpy as np


def random_rollouts(system, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` ``(states (H+1, D), controls (H, F))`` pairs, controls uniform in ``±u_max``."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        r = system.real_rollout(lambda _x: rng.uniform(-system.u_max, system.u_max, 1), seed=k)
        out.append((r.states, r.controls))
    return out
