"""OMOPSO's variants on constrained test problems with known fronts: feasibility-first dominance
keeps only feasible members in the archive (the run's front) and reaches the true front."""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.core.population import Population
from pymoo.problems import get_problem

import omopso_rl
from omopso_rl.algorithms.omopso import algorithm as omopso_algorithm
from omopso_rl.algorithms.registry import ALGORITHMS
from omopso_rl.analysis.indicators import igd_plus

VARIANTS = [name for name in ALGORITHMS if name.startswith("omopso")]


def violations(problem: str, X: np.ndarray) -> np.ndarray:
    G = get_problem(problem).evaluate(X, return_values_of=["G"])
    return np.maximum(np.asarray(G), 0.0).max(axis=1)


def test_every_omopso_variant_is_tested():
    assert {"omopso", "omopso-plus", "omopso-bb"} <= set(VARIANTS)


@pytest.mark.parametrize("problem", ["bnh", "srn"])
@pytest.mark.parametrize("algorithm", VARIANTS)
def test_the_front_is_feasible_and_near_the_known_front(algorithm, problem):
    record = omopso_rl.train(problem, algorithm=algorithm, pop_size=20, generations=25, seed=1)
    assert len(record.front) > 5
    assert np.all(violations(problem, record.weights) == 0.0)
    known = get_problem(problem).pareto_front()
    span = known.max(axis=0) - known.min(axis=0)
    # IGD+ in units of the front's range (maximised: the objectives negated)
    distance = igd_plus(-record.front / span, -known / span)
    assert distance < 0.05, distance


def test_without_feasibility_first_the_front_holds_infeasible_members(monkeypatch):
    # the check above can fail: SRN's unconstrained front lies partly outside its constraints
    monkeypatch.setattr(omopso_algorithm, "feasibility_first", lambda evaluated: None)
    record = omopso_rl.train("srn", algorithm="omopso", pop_size=20, generations=25, seed=1)
    assert np.any(violations("srn", record.weights) > 0.0)


def test_feasibility_first_orders_by_violation():
    population = Population.new(
        F=np.array([[1.0, 2.0], [0.0, 0.0], [5.0, 5.0]]), CV=np.array([[0.0], [2.0], [1.0]])
    )
    omopso_algorithm.feasibility_first(population)
    F = population.get("F")
    big = omopso_algorithm.INFEASIBLE_OBJECTIVE
    np.testing.assert_array_equal(F, [[1.0, 2.0], [big + 2.0, big + 2.0], [big + 1.0, big + 1.0]])
