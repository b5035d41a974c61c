"""Training the learners' GP on real data: exact, or FITC once the data outgrow ``inducing_inputs``.

Every learner trains one GP on its own inputs and targets (the state and
control for ``pilco``, the difference from a reference for ``difference``,
the residual of the simplified model for ``residual``); the training is the
same for all. The first fit tries PILCO's default start and
``gp_restarts`` random ones; later fits start from the previous optimum and
the default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from simpilco.engine import (
    GPFit,
    GPHyperparameters,
    GPPosterior,
    fit_gp,
    fitc_negative_log_likelihood,
    fitc_posterior,
    make_data,
    noise_variance,
    select_inducing_inputs,
)
from simpilco.learners.context import LearningContext

__all__ = ["FittedGP", "fit_dynamics_gp", "gp_padding", "observation_noise"]


def gp_padding(n: int, horizon: int) -> int:
    """Training-set size the GP is padded to, so jitted code is rarely recompiled.

    Rounds ``n`` up to a multiple of ``horizon * ceil(r / 8)`` where ``r`` is
    the number of rollouts' worth of data: a recompilation per rollout for
    the first eight, then every second, and so on; padding never exceeds
    about one eighth of the data.
    """
    rollouts = -(-n // horizon)
    quantum = horizon * (-(-rollouts // 8))
    return -(-n // quantum) * quantum


@dataclass(frozen=True)
class FittedGP:
    """A trained GP and the posterior the policy is optimised on.

    Attributes:
        fit: the exact GP's fit (hyperparameters, log likelihood).
        dynamics: the posterior used for prediction: the exact one, or FITC.
        inducing: ``(M, p)`` inducing inputs of the FITC posterior, or ``None``.
        n_train: training points.
        sparse_nll: FITC negative log likelihood, or ``None``.
    """

    fit: GPFit
    dynamics: GPPosterior
    inducing: np.ndarray | None
    n_train: int
    sparse_nll: Any = None

    @property
    def hyperparameters(self) -> GPHyperparameters:
        """The exact GP's optimum (the next fit's start)."""
        return self.fit.hyperparameters

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays saved with a policy: ``gp_<hyperparameter>`` and ``gp_inducing``."""
        hyper = {"gp_" + k: np.asarray(v) for k, v in self.hyperparameters._asdict().items()}
        return hyper | ({} if self.inducing is None else {"gp_inducing": np.asarray(self.inducing)})

    def metrics(self, inducing_inputs: int) -> dict[str, Any]:
        """The GP's entries of a ``metrics.jsonl`` line."""
        hyper = self.hyperparameters
        line: dict[str, Any] = {
            "n_train": self.n_train,
            "gp": {
                "lengthscales": np.exp(np.asarray(hyper.log_lengthscales)),
                "signal_std": np.exp(np.asarray(hyper.log_signal_std)),
                "noise_std": np.sqrt(np.asarray(noise_variance(hyper))),
                "log_likelihood": self.fit.log_likelihood,
            },
        }
        if self.inducing is not None:
            line["sparse_gp"] = {
                "inducing_inputs": inducing_inputs,
                "negative_log_likelihood": self.sparse_nll,
            }
        return line


def observation_noise(hyper: GPHyperparameters) -> np.ndarray:
    """``(D,)`` the variance of the noise on a recorded state, as a dynamics GP with
    hyperparameters ``hyper`` reads: ``sigma_n^2 / 2``. A target ``x_{t+1} - f(x_t, u_t)``
    holds the noise of two observations, ``e_{t+1} - (df/dx) e_t`` with ``df/dx ~= I``
    over a period (the reading of PILCO's ``propagate.m``, where it is left out)."""
    return np.asarray(noise_variance(hyper)) / 2.0


def fit_dynamics_gp(
    ctx: LearningContext,
    inputs: np.ndarray,
    targets: np.ndarray,
    index: int,
    previous: GPHyperparameters | None,
) -> FittedGP:
    """Train the GP on ``inputs`` ``(n, p)`` and ``targets`` ``(n, D)``.

    Past ``inducing_inputs`` points the policy is optimised on FITC with the
    exact GP's hyperparameters and inducing inputs spread over the data.
    They are not fitted to the FITC likelihood as in PILCO's ``train.m``: on
    a cart-pole that raised the predicted J of a policy from 14.0 (exact GP)
    to 22-25 (``docs/notes/sparse-gp.md``).
    """
    config = ctx.config
    pad_to = gp_padding(len(inputs), ctx.system.horizon)
    fit = fit_gp(
        inputs,
        targets,
        restarts=config.gp_restarts if previous is None else 0,
        seed=ctx.seed(index, "gp"),
        max_iter=config.gp_iterations,
        pad_to=pad_to,
        start=previous,
    )
    n_inducing = config.inducing_inputs
    if not 0 < n_inducing < len(inputs):
        return FittedGP(fit, fit.posterior, None, int(len(inputs)))
    data = make_data(inputs, targets, pad_to)
    inducing = select_inducing_inputs(inputs, n_inducing, fit.hyperparameters)
    dynamics = fitc_posterior(data, fit.hyperparameters, inducing)
    nll = np.asarray(fitc_negative_log_likelihood(data, fit.hyperparameters, inducing))
    return FittedGP(fit, dynamics, inducing, int(len(inputs)), nll)
