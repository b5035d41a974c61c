"""The automatic CMA-ES population (``cma_popsize = 0``)."""

import cma
import numpy as np
import pytest

from simpilco.engine import RBFPolicy
from simpilco.learners import anchored_search
from simpilco.learners.cma_start import automatic_popsize
from simpilco.learners.config import LearnerConfig
from simpilco.learners.loop import resolve_defaults
from simpilco.learners.options import CMAOptions
from simpilco.systems import get_system


def _searched_dimension(system, centres: int, monkeypatch) -> int:
    """The dimension the anchored CMA-ES searches, as its optimiser is handed it."""
    seen = []

    class DimensionSeenError(Exception):
        """The dimension is all this needs."""

    def spy(objective, x0, **kwargs):
        seen.append(np.size(x0))
        raise DimensionSeenError

    policy = RBFPolicy.for_system(system, centres)
    with monkeypatch.context() as patch:
        patch.setattr(anchored_search, "CMARun", spy)
        with pytest.raises(DimensionSeenError):
            anchored_search.anchored_cma(
                system, policy, seed=0, sigma=1.0, popsize=4, generations=3
            )
    return seen[0]


@pytest.mark.parametrize("centres", [2, 7, 20, 60])
def test_a_one_degree_of_freedom_system_gets_pycmas_default_for_what_it_searches(
    centres, monkeypatch
):
    system = get_system("pendulum-spring/k100")
    n = _searched_dimension(system, centres, monkeypatch)
    default = cma.CMAEvolutionStrategy(np.zeros(n), 1.0, {"verbose": -9}).popsize
    assert automatic_popsize(CMAOptions(), system, centres) == default


@pytest.mark.parametrize("centres", [20, 100])
def test_a_cart_pole_and_the_plain_search_keep_40(centres):
    assert automatic_popsize(CMAOptions(), get_system("cartpole-band/k25"), centres) == 40
    plain = CMAOptions(anchor=False)
    assert automatic_popsize(plain, get_system("pendulum-spring/k100"), centres) == 40


@pytest.mark.parametrize("learner", ["difference", "residual"])
def test_a_run_records_the_population_it_searches_with(learner):
    """``cma_popsize = 0`` is resolved before config.json is written, so a resumed run keeps
    the population it started with; a population asked for is kept."""
    for name in ("pendulum-spring/k100", "cartpole-band/k25"):
        system = get_system(name)
        config = resolve_defaults(LearnerConfig.build(learner), system)
        expected = automatic_popsize(config.options.cma, system, config.n_centres)
        assert config.options.cma.popsize == expected > 0
        asked = resolve_defaults(LearnerConfig.build(learner, cma_popsize=24), system)
        assert asked.options.cma.popsize == 24
