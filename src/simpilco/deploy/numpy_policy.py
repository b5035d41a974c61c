"""Evaluate an exported simpilco policy with NumPy alone (no JAX, no simpilco).

This file is self-contained: copy it next to your robot's control loop, or
load it by path, and it needs only NumPy::

    import importlib.util
    spec = importlib.util.spec_from_file_location("numpy_policy", "numpy_policy.py")
    numpy_policy = importlib.util.module_from_spec(spec); spec.loader.exec_module(numpy_policy)

    policy = numpy_policy.load("policy.npz")   # written by `simpilco export RUN --out policy.npz`
    u = policy(state)                          # state (D,) -> control (F,), or (n, D) -> (n, F)

Formula ``simpilco.rbf-sin-squash/1`` (PILCO's RBF controller,
:class:`simpilco.engine.policies.RBFPolicy`): features
``f = [x without angles, sin(x_angles), cos(x_angles)]`` (P of them), then
for every control ``a``

.. math::

    z_a = \\sum_i \\beta_{ai}\\, s_f^2 \\exp\\Big(-\\tfrac12 \\big\\|
          (c_i - f) \\odot e^{-\\log \\ell_a}\\big\\|^2\\Big), \\qquad
    u_a = u_{max} \\frac{9 \\sin z_a + \\sin 3 z_a}{8},

with centres ``c`` (N, P), weights ``beta`` (F, N) (the policy GP's
``(K_a + s_n^2 I)^{-1} t_a``, computed at export), log-lengthscales (F, P)
and ``s_f = 1``. The arithmetic follows the JAX policy's order, so both
agree to rounding (about 1e-15).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FORMULA", "RBFSinSquashPolicy", "load"]

FORMULA = "simpilco.rbf-sin-squash/1"
"""The formula this module evaluates (stored in the file as ``formula``)."""


class RBFSinSquashPolicy:
    """The exported RBF policy (see the module docstring).

    Args:
        centres: (N, P) RBF centres in feature space.
        weights: (F, N) weights ``beta``.
        log_lengthscales: (F, P).
        u_max: control bound.
        state_dim: D.
        angle_indices: state coordinates that are angles.
        signal_std: ``s_f`` of the policy GP (1 for simpilco's policies).
    """

    def __init__(
        self, centres, weights, log_lengthscales, u_max, state_dim, angle_indices, signal_std=1.0
    ):
        self.centres = np.asarray(centres, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        self.inv_lengthscales = np.exp(-np.asarray(log_lengthscales, dtype=float))
        self.u_max = float(u_max)
        self.state_dim = int(state_dim)
        self.angles = [int(a) for a in angle_indices]
        self.kept = [i for i in range(self.state_dim) if i not in self.angles]
        self.signal_var = float(signal_std) ** 2
        N, P = self.centres.shape
        F = self.weights.shape[0]
        if self.weights.shape != (F, N) or self.inv_lengthscales.shape != (F, P):
            raise ValueError(
                f"inconsistent shapes: centres {self.centres.shape}, weights "
                f"{self.weights.shape}, log_lengthscales {self.inv_lengthscales.shape}"
            )
        if len(self.kept) + 2 * len(self.angles) != P:
            raise ValueError(f"{P} features do not fit D = {state_dim} with angles {self.angles}")
        # (1, F, N, P) views so one state is a single broadcast.
        self._c = self.centres[None, None, :, :]
        self._il = self.inv_lengthscales[None, :, None, :]

    @property
    def control_dim(self) -> int:
        """F, the number of controls."""
        return self.weights.shape[0]

    def features(self, x: np.ndarray) -> np.ndarray:
        """``[x without angles, sin(angles), cos(angles)]`` of states (n, D): (n, P)."""
        a = x[:, self.angles]
        return np.concatenate([x[:, self.kept], np.sin(a), np.cos(a)], axis=1)

    def pre_squash(self, x: np.ndarray) -> np.ndarray:
        """``z`` (n, F) at states (n, D)."""
        f = self.features(x)[:, None, None, :]
        diff = (self._c - f) * self._il
        k = self.signal_var * np.exp(-0.5 * (diff * diff).sum(-1))
        return (k * self.weights[None]).sum(-1)

    def __call__(self, state) -> np.ndarray:
        """Control (F,) at a state (D,), or (n, F) at states (n, D)."""
        x = np.asarray(state, dtype=float)
        single = x.ndim == 1
        z = self.pre_squash(x.reshape(-1, self.state_dim))
        u = self.u_max * (9.0 * np.sin(z) + np.sin(3.0 * z)) / 8.0
        return u[0] if single else u


def load(path) -> RBFSinSquashPolicy:
    """Read a policy file written by ``simpilco export``.

    Raises:
        ValueError: the file holds another formula.
    """
    with np.load(path) as z:
        formula = str(z["formula"])
        if formula != FORMULA:
            raise ValueError(f"{path} holds formula {formula!r}; this evaluator knows {FORMULA!r}")
        return RBFSinSquashPolicy(
            z["centres"],
            z["weights"],
            z["log_lengthscales"],
            z["u_max"],
            z["state_dim"],
            z["angle_indices"],
            z["signal_std"],
        )
