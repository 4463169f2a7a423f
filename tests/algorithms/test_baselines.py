"""The pymoo MOEAs: reference directions, options, populations and equal evaluation budgets."""

from __future__ import annotations

import importlib
from math import comb

import numpy as np
import pytest

from omopso_rl.algorithms.baselines import das_dennis_partitions, reference_directions
from omopso_rl.algorithms.registry import ALGORITHMS, make_algorithm, population_algorithms
from omopso_rl.core.errors import UserError
from omopso_rl.evaluation.problem import make_problem
from omopso_rl.run.runner import RunSpec, run


def _available(name: str) -> bool:
    """Whether the factory of ``name`` can be imported (OMOPSO-RL may not be built yet)."""
    module, attribute = str(ALGORITHMS[name].factory).split(":")
    try:
        return hasattr(importlib.import_module(module), attribute)
    except ImportError:
        return False


ALL = [  # the pymoo Algorithms; an algorithm that trains on its own has its own tests
    pytest.param(name, marks=pytest.mark.skipif(not _available(name), reason=f"{name} not built"))
    for name in population_algorithms()
]
BASELINES = ["nsga2", "nsga3", "moead", "smsemoa"]


@pytest.mark.parametrize(
    ("n_obj", "n_points", "expected"),
    [(2, 20, 19), (2, 10, 9), (4, 20, 3), (3, 15, 4), (3, 21, 5), (3, 20, None), (4, 10, 2)],
)
def test_das_dennis_partitions(n_obj, n_points, expected):
    assert das_dennis_partitions(n_obj, n_points) == expected
    if expected is not None:
        assert comb(expected + n_obj - 1, n_obj - 1) == n_points


@pytest.mark.parametrize(("n_obj", "n_points"), [(2, 20), (4, 20), (3, 10), (2, 7)])
def test_reference_directions_fill_the_population(n_obj, n_points):
    directions = reference_directions(n_obj, n_points)
    assert directions.shape == (n_points, n_obj)
    assert np.all(directions >= -1e-12)
    np.testing.assert_allclose(directions.sum(axis=1), 1.0, atol=1e-9)
    assert len(np.unique(directions.round(9), axis=0)) == n_points
    # the same directions every time (energy points have a fixed seed)
    np.testing.assert_array_equal(directions, reference_directions(n_obj, n_points))


def test_reference_directions_reject_one_objective():
    with pytest.raises(UserError):
        reference_directions(1, 20)


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("nsga2", {"crossover": 1}, "unknown option 'crossover'"),
        ("nsga3", {"eliminate_duplicates": "yes"}, "must be true or false"),
        ("moead", {"n_neighbors": 50}, "n_neighbors must lie in"),
        ("moead", {"n_neighbors": 2.5}, "must be an integer"),
        ("smsemoa", {"n_offsprings": 1}, "unknown option 'n_offsprings'"),
    ],
)
def test_bad_options_are_user_errors(name, options, message):
    with pytest.raises(UserError, match=message):
        make_algorithm(name, 20, 2, options)


def test_accepted_options_reach_pymoo():
    algorithm = make_algorithm("moead", 10, 2, {"n_neighbors": 4, "prob_neighbor_mating": 0.5})
    assert algorithm.n_neighbors == 4
    assert float(algorithm.selection.prob.value) == 0.5


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize(
    ("env_id", "n_obj"), [("mo-mountaincar-v0", 3), ("deep-sea-treasure-v0", 2)]
)
def test_population_size_is_pop_size(name, env_id, n_obj):
    problem = make_problem(env_id, episodes=1, max_episode_steps=3)
    assert problem.n_obj == n_obj
    algorithm = make_algorithm(name, 10, n_obj)
    algorithm.setup(problem, termination=("n_gen", 3), seed=1, verbose=False)
    while algorithm.has_next():
        algorithm.next()
        assert len(algorithm.pop) == 10
    assert problem.counts()["evaluations"] == 3 * 10


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize(
    "env_id", ["deep-sea-treasure-v0", "mo-mountaincar-v0", "mo-reacher-v5"]
)  # 2, 3 and 4 objectives
@pytest.mark.slow
def test_equal_budgets(name, env_id):
    if name == "como-cmaes" and env_id != "deep-sea-treasure-v0":
        pytest.skip("COMO-CMA-ES is bi-objective (refused on more objectives: test_panel.py)")
    pop_size, generations, episodes, cap = 6, 3, 2, 4
    record = run(
        RunSpec(
            env_id=env_id,
            algorithm=name,
            pop_size=pop_size,
            generations=generations,
            episodes=episodes,
            max_episode_steps=cap,
            seed=5,
        )
    )
    history = record.history
    np.testing.assert_array_equal(history["generation"], np.arange(generations + 1))
    expected = pop_size * np.arange(1, generations + 2)
    np.testing.assert_array_equal(history["evaluations"], expected)
    np.testing.assert_array_equal(history["episodes"], episodes * expected)
    # every episode is cut at `cap` steps, so steps never exceed that bound
    assert np.all(history["steps"] <= cap * episodes * expected)
    assert np.all(np.diff(history["steps"]) > 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
def test_same_seed_same_front_other_seed_other_front(name):
    def front(seed):
        spec = RunSpec(
            env_id="mo-mountaincar-v0",
            algorithm=name,
            pop_size=6,
            generations=2,
            episodes=1,
            max_episode_steps=20,
            seed=seed,
        )
        return run(spec).weights

    first, again, other = front(1), front(1), front(2)
    np.testing.assert_array_equal(first, again)
    assert first.shape != other.shape or not np.allclose(first, other)
