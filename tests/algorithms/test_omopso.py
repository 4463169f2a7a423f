"""OMOPSO as a pymoo Algorithm: quality floors on known fronts, counting, determinism, NaNs.

The floors hold at 5,000 evaluations (swarm 50, 100 generations) for every seed tried, with a
wide margin over the same algorithm without its social term.
"""

import math

import moocore
import numpy as np
import pytest
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.problems import get_problem

import omopso_rl
from omopso_rl.algorithms.omopso.algorithm import OMOPSO, OMOPSOParameters
from omopso_rl.core.dominance import non_dominated_mask
from omopso_rl.core.errors import UserError

PROBLEMS = {
    "zdt1": {},
    "zdt2": {},
    "zdt3": {},
    "zdt6": {},
    "dtlz2": {"n_var": 12, "n_obj": 3},
}

# (variant, problem): (most IGD+ allowed, least share of the true front's hypervolume)
FLOORS = {
    ("classic", "zdt1"): (0.10, 0.80),
    ("classic", "zdt2"): (0.08, 0.80),
    ("classic", "zdt3"): (0.30, 0.55),
    ("classic", "zdt6"): (0.03, 0.90),
    ("classic", "dtlz2"): (0.08, 0.85),
    ("paper", "zdt1"): (0.30, 0.55),
    ("paper", "zdt2"): (0.30, 0.40),
    ("paper", "zdt3"): (0.60, 0.30),
    ("paper", "zdt6"): (0.10, 0.75),
    ("paper", "dtlz2"): (0.10, 0.75),
}


def _quality(name, res):
    problem = get_problem(name, **PROBLEMS[name])
    front = problem.pareto_front()
    reference = 1.1 * front.max(axis=0)
    share = moocore.hypervolume(res.F, ref=reference) / moocore.hypervolume(front, ref=reference)
    return moocore.igd_plus(res.F, front), share


def _run(name, seed=0, pop_size=50, n_gen=100, **options):
    problem = get_problem(name, **PROBLEMS[name])
    return minimize(problem, OMOPSO(pop_size=pop_size, **options), ("n_gen", n_gen), seed=seed)


@pytest.mark.slow
@pytest.mark.parametrize("variant, name", sorted(FLOORS))
def test_quality_floor(variant, name):
    igd_plus, share = _quality(name, _run(name, variant=variant))
    most_igd_plus, least_share = FLOORS[variant, name]
    assert igd_plus <= most_igd_plus
    assert share >= least_share


@pytest.mark.slow
@pytest.mark.parametrize("variant, name", [("paper", "zdt1"), ("classic", "dtlz2")])
def test_without_social_term_falls_below_the_floor(variant, name):
    igd_plus, share = _quality(name, _run(name, variant=variant, c2=0.0))
    most_igd_plus, least_share = FLOORS[variant, name]
    assert igd_plus > most_igd_plus
    assert share < least_share


class CountingProblem(Problem):
    """ZDT1 on few variables that records every row it is asked to evaluate."""

    def __init__(self, n_var=4):
        super().__init__(n_var=n_var, n_obj=2, xl=0.0, xu=1.0)
        self.calls = []

    def _evaluate(self, X, out, *args, **kwargs):
        self.calls.append(np.array(X, copy=True))
        f1 = X[:, 0]
        g = 1 + 9 * X[:, 1:].mean(axis=1)
        out["F"] = np.column_stack([f1, g * (1 - np.sqrt(f1 / g))])


@pytest.mark.parametrize("variant", ["paper", "classic"])
def test_generations_cost_exactly_one_swarm_each(variant):
    problem = CountingProblem()
    res = minimize(problem, OMOPSO(pop_size=13, variant=variant), ("n_gen", 7), seed=1)
    assert len(problem.calls) == 7
    assert all(len(X) == 13 for X in problem.calls)
    assert res.algorithm.evaluator.n_eval == 7 * 13
    # the archive holds only solutions that were evaluated
    evaluated = np.concatenate(problem.calls)
    for x in res.X:
        assert np.any(np.all(evaluated == x, axis=1))


def test_evaluation_budget_counts_whole_swarms():
    problem = CountingProblem()
    res = minimize(problem, OMOPSO(pop_size=10), ("n_eval", 60), seed=1)
    assert sum(len(X) for X in problem.calls) == 60
    assert res.algorithm.evaluator.n_eval == 60


def test_generation_loop_exposes_archive_each_generation():
    problem = CountingProblem()
    algorithm = OMOPSO(pop_size=12)
    algorithm.setup(problem, termination=("n_gen", 6), seed=2)
    generations = 0
    while algorithm.has_next():
        algorithm.next()
        generations += 1
        front = algorithm.opt
        assert isinstance(front, Population) and len(front) > 0
        assert front is algorithm.archive
        assert isinstance(algorithm.leaders, Population)
        assert 0 < len(algorithm.leaders) <= 12
        assert non_dominated_mask(front.get("F")).all()
        assert algorithm.evaluator.n_eval == generations * 12
    assert generations == 6
    res = algorithm.result()
    np.testing.assert_array_equal(res.F, algorithm.opt.get("F"))


def test_archive_respects_its_capacity():
    res = _run("zdt1", pop_size=40, n_gen=60, archive_capacity=15)
    assert len(res.F) == 15
    assert non_dominated_mask(res.F).all()


def test_same_seed_same_archive_different_seed_different_archive():
    for variant in ("paper", "classic"):
        first = _run("zdt1", seed=3, pop_size=20, n_gen=15, variant=variant)
        again = _run("zdt1", seed=3, pop_size=20, n_gen=15, variant=variant)
        other = _run("zdt1", seed=4, pop_size=20, n_gen=15, variant=variant)
        np.testing.assert_array_equal(first.X, again.X)
        np.testing.assert_array_equal(first.F, again.F)
        assert first.X.shape != other.X.shape or not np.allclose(first.X, other.X)


class PartlyFailingProblem(CountingProblem):
    """Gives NaN in the second objective wherever ``x[0] > 0.6``."""

    def _evaluate(self, X, out, *args, **kwargs):
        super()._evaluate(X, out, *args, **kwargs)
        out["F"][X[:, 0] > 0.6, 1] = np.nan


def test_nan_objectives_never_enter_archive_or_leaders():
    problem = PartlyFailingProblem()
    res = minimize(problem, OMOPSO(pop_size=20), ("n_gen", 20), seed=0)
    assert any((X[:, 0] > 0.6).any() for X in problem.calls)
    assert len(res.F) > 0 and np.isfinite(res.F).all()
    assert np.isfinite(res.algorithm.leaders.get("F")).all()
    assert np.all(res.X[:, 0] <= 0.6)


class FailingProblem(CountingProblem):
    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = np.full((len(X), 2), np.nan)


def test_all_failed_evaluations_leave_an_empty_archive():
    res = minimize(FailingProblem(), OMOPSO(pop_size=8), ("n_gen", 4), seed=0)
    assert res.X is None
    assert len(res.algorithm.archive) == 0
    assert res.algorithm.evaluator.n_eval == 32


def test_defaults_are_the_papers():
    parameters = OMOPSO(pop_size=20).parameters
    assert parameters.variant == "paper"
    assert parameters.inertia == (0.5, 0.1)
    assert parameters.c1 == 1.5 and parameters.c2 == 1.5
    assert parameters.mutation_probability == 0.1
    assert parameters.distribution_index == 15
    assert not parameters.random_per_dimension


def test_classic_defaults_follow_jmetal():
    algorithm = OMOPSO(pop_size=100, variant="classic")
    parameters = algorithm.parameters
    assert parameters.inertia == (0.1, 0.5)
    assert parameters.c1 == (1.5, 2.0) and parameters.c2 == (1.5, 2.0)
    assert parameters.epsilon == 0.0075
    assert parameters.perturbation == 0.5
    assert parameters.archive_capacity == math.inf
    algorithm.setup(CountingProblem(n_var=8), termination=("n_gen", 2), seed=0)
    assert algorithm.mutation_probability == pytest.approx(1 / 8)


def test_schedule_length_follows_the_termination():
    algorithm = OMOPSO(pop_size=10)
    algorithm.setup(CountingProblem(), termination=("n_gen", 37), seed=0)
    assert algorithm._planned_generations() == 37
    algorithm = OMOPSO(pop_size=10)
    algorithm.setup(CountingProblem(), termination=("n_eval", 95), seed=0)
    assert algorithm._planned_generations() == 10


def test_package_reexports_the_algorithm():
    assert omopso_rl.OMOPSO is OMOPSO


@pytest.mark.parametrize(
    "options, message",
    [
        ({"variant": "turbo"}, "variant"),
        ({"mutation_probability": 1.5}, "mutation_probability"),
        ({"epsilon": "big"}, "epsilon"),
        ({"epsilon": -0.1}, "epsilon"),
        ({"archive_capacity": 0}, "archive_capacity"),
        ({"boundary": "wrap"}, "boundary"),
        ({"c1": (2.0, 1.0)}, "c1"),
        ({"pop_size": 0}, "pop_size"),
        ({"archive": object()}, "archive"),
        ({"pop_sise": 20}, "pop_sise"),
        ({"variant": "classic", "inertia": (0.5, 0.1)}, "inertia"),
    ],
)
def test_bad_options_are_user_errors(options, message):
    with pytest.raises(UserError, match=message):
        OMOPSO(**options)


def test_unbounded_problem_is_a_user_error():
    class Unbounded(Problem):
        def __init__(self):
            super().__init__(n_var=2, n_obj=2)

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = X

    with pytest.raises(UserError, match="bounds"):
        minimize(Unbounded(), OMOPSO(pop_size=4), ("n_gen", 2), seed=0)


def test_epsilon_per_objective_must_match_the_objectives():
    with pytest.raises(UserError, match="epsilon"):
        minimize(CountingProblem(), OMOPSO(pop_size=4, epsilon=[0.1, 0.1, 0.1]), ("n_gen", 2))
    res = minimize(CountingProblem(), OMOPSO(pop_size=4, epsilon=[0.1, 0.01]), ("n_gen", 2))
    np.testing.assert_allclose(res.algorithm.epsilon, [0.1, 0.01])


def test_parameters_dataclass_is_frozen():
    parameters = OMOPSOParameters.for_variant("paper", 20)
    with pytest.raises(AttributeError):
        parameters.c1 = 2.0
