"""Learner budgets small enough for unit tests (seconds per run, results meaningless).

``TINY`` is keyword arguments of :func:`simpilco.learners.learn` for every
learner (a 1 s rollout), ``TINY_CMA`` adds the CMA-ES start's budgets for
``difference`` and ``residual``, ``TINY_RESIDUAL`` the replanned search's for
``residual``; ``BUDGET_ARGS`` and ``CMA_BUDGET_ARGS`` are the
same budgets as ``simpilco learn`` options, without the rollout length (a user
system has no ``duration`` field).
"""

TINY_BUDGETS = dict(policy_iterations=3, gp_iterations=10, gp_restarts=0, n_centres=4)
CMA_BUDGETS = dict(cma_generations=4, cma_popsize=6, cma_refine_iterations=3)
TINY = dict(system_overrides={"duration": 1.0}, **TINY_BUDGETS, plots=False, quiet=True)
TINY_CMA = {**TINY, **CMA_BUDGETS}
TINY_RESIDUAL = {**TINY_CMA, "replan_generations": 3, "replan_extension": 0}


def _flags(options: dict) -> list[str]:
    return [
        arg
        for name, value in options.items()
        for arg in ("--" + name.replace("_", "-"), str(value))
    ]


BUDGET_ARGS = [*_flags(TINY_BUDGETS), "--no-plots"]
CMA_BUDGET_ARGS = [*BUDGET_ARGS, *_flags(CMA_BUDGETS)]
