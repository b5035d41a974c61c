"""CMA-ES that goes on where it stopped: :class:`CMARun` and the anchored search's extension."""

import cma
import numpy as np
import pytest

from simpilco.engine import RBFPolicy
from simpilco.learners import anchored_search
from simpilco.learners.anchored_search import anchored_cma
from simpilco.learners.optimisers import CMARun
from simpilco.systems import get_system


def _rosenbrock(X):
    X = np.asarray(X)
    return (100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2).sum(1)


def test_a_run_advanced_in_steps_is_pycmas_own_search_of_the_whole_budget():
    """Two steps of 15 and 25 generations: the best point pycma finds in 40 generations
    of one strategy seeded as the run seeds it."""
    x0 = np.full(6, 2.0)
    run = CMARun(_rosenbrock, x0, sigma=0.5, popsize=8, seed=5)
    run.advance(15)
    stepped = run.advance(25)

    seed = int(np.random.default_rng(5).integers(1, 2**31 - 1))
    es = cma.CMAEvolutionStrategy(x0, 0.5, {"seed": seed, "popsize": 8, "verbose": -9})
    for _ in range(40):
        candidates = es.ask()
        es.tell(candidates, _rosenbrock(np.stack(candidates)).tolist())
    assert stepped.iterations == 40
    assert stepped.evaluations == 8 * 40
    np.testing.assert_array_equal(stepped.x, es.result.xbest)
    assert stepped.value == es.result.fbest


def test_a_converged_run_is_over_and_advancing_it_changes_nothing():
    def sphere(X):
        return (np.asarray(X) ** 2).sum(1)

    run = CMARun(sphere, np.ones(3), sigma=0.5, popsize=6, seed=1)
    first = run.advance(5000)
    assert run.finished and first.iterations < 5000
    again = run.advance(100)
    assert again.iterations == first.iterations
    np.testing.assert_array_equal(again.x, first.x)


@pytest.fixture(scope="module")
def cartpole():
    system = get_system("cartpole")
    return system, RBFPolicy.for_system(system, 20)


def _search(cartpole, extension):
    system, policy = cartpole
    return anchored_cma(
        system, policy, seed=3, sigma=1.0, popsize=8, generations=4, runs=2, extension=extension
    )


def _checks_all(monkeypatch, outcome: bool):
    """Every rollout of the search's success check succeeds (True) or fails (False)."""

    def checked(model, system, policy, flat, starts):
        return [outcome] * len(starts)

    monkeypatch.setattr(anchored_search, "rollouts_succeed", checked)


def test_a_chosen_run_that_fails_its_check_goes_on_for_the_extension(cartpole, monkeypatch):
    _checks_all(monkeypatch, False)
    plain, extended = _search(cartpole, 0), _search(cartpole, 6)
    assert plain.generations == 4
    assert extended.generations == 4 + 6
    # Only the chosen run went on: the other is the same policy as without the extension.
    np.testing.assert_array_equal(extended.others[0], plain.others[0])
    assert not np.array_equal(extended.theta, plain.theta)


def test_a_chosen_run_that_passes_its_check_stops_at_the_planned_budget(cartpole, monkeypatch):
    plain = _search(cartpole, 0)
    _checks_all(monkeypatch, True)
    passing = _search(cartpole, 6)
    assert passing.generations == 4
    np.testing.assert_array_equal(passing.theta, plain.theta)
