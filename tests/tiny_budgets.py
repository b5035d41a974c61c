"""Learner budgets small enough for unit tests (seconds per run, results meaningless).

``TINY`` is :class:`~simpilco.learners.LearnerConfig` keyword arguments (a 1 s
rollout); ``BUDGET_ARGS`` the same budgets as ``simpilco learn`` options, without
the rollout length (a user system has no ``duration`` field).
"""

TINY_BUDGETS = dict(
    policy_iterations=3,
    gp_iterations=10,
    gp_restarts=0,
    n_centres=4,
    cma_generations=4,
    cma_popsize=6,
    cma_refine_iterations=3,
)
TINY = dict(system_overrides={"duration": 1.0}, **TINY_BUDGETS, plots=False, quiet=True)
BUDGET_ARGS = [
    arg
    for name, value in TINY_BUDGETS.items()
    for arg in ("--" + name.replace("_", "-"), str(value))
] + ["--no-plots"]
