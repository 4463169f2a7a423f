"""OMOPSO-BB: bare-bones moves, elitist survival and the dominance rule for personal bests, each
an option of every OMOPSO variant; the shared NSGA-II survival they rest on."""

import numpy as np
import pytest
from pymoo.algorithms.moo.nsga2 import RankAndCrowding
from pymoo.core.population import Population
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from omopso_rl.algorithms.omopso.algorithm import OMOPSO
from omopso_rl.algorithms.omopso.survival import Elitist, Generational, Swarm
from omopso_rl.algorithms.omopso.velocity import BareBones, VelocityRule
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.core.dominance import elitist_survivors, non_dominated_ranks
from omopso_rl.core.errors import UserError


@pytest.mark.parametrize("seed", range(5))
def test_the_ranks_are_pymoo_s_non_dominated_sorting(seed):
    F = np.random.default_rng(seed).integers(0, 6, size=(40, 3)).astype(float)  # many ties
    fronts = NonDominatedSorting().do(F)
    expected = np.empty(len(F), dtype=int)
    for rank, front in enumerate(fronts):
        expected[front] = rank
    assert np.array_equal(non_dominated_ranks(F), expected)


@pytest.mark.parametrize("seed", range(5))
def test_the_survivors_are_pymoo_s_rank_and_crowding(seed):
    # continuous values: no ties in crowding, so the kept set is the same as pymoo's
    F = np.random.default_rng(seed).random((40, 2))
    kept = elitist_survivors(F, 20)
    population = Population.new(F=F)
    theirs = RankAndCrowding().do(get_problem("zdt1"), population, n_survive=20)
    assert sorted(kept.tolist()) == sorted(
        int(np.flatnonzero((F == f).all(axis=1))[0]) for f in theirs.get("F")
    )
    assert len(set(kept.tolist())) == 20


def test_survival_keeps_whole_fronts_and_cuts_the_last_by_crowding():
    # front 0: three points; front 1: four points, of which the two extremes are least crowded
    F = np.array([[0, 3], [1, 1], [3, 0], [1, 4], [2, 3], [3, 2], [4, 1.0]])
    kept = elitist_survivors(F, 5)
    assert kept[:3].tolist() == [0, 1, 2]
    assert sorted(kept[3:].tolist()) == [3, 6]


def _swarm(F, X, V, best_F):
    particles = Population.new(X=np.asarray(X, float), F=np.asarray(F, float))
    best = Population.new(X=np.asarray(X, float), F=np.asarray(best_F, float))
    return Swarm(particles, np.asarray(V, float), best)


def test_elitist_survival_keeps_the_best_of_old_and_moved():
    old = _swarm([[1, 1], [5, 5]], [[0.0], [1.0]], [[0.1], [0.2]], [[1, 1], [5, 5]])
    # the first particle moved to a worse place, the second to a better one
    moved = Swarm(
        Population.new(X=np.array([[0.5], [0.7]]), F=np.array([[2, 2], [0.5, 0.5]])),
        np.array([[0.5], [-0.3]]),
        old.personal_best,
    )
    swarm, stats = Elitist("dominance")(old, moved, 2)
    assert sorted(swarm.particles.get("F").tolist()) == [[0.5, 0.5], [1, 1]]
    # each survivor carries its own velocity: the old one the velocity it had, the moved its own
    for f, v in zip(swarm.particles.get("F").tolist(), swarm.velocity[:, 0], strict=True):
        assert v == (0.1 if f == [1, 1] else -0.3)
    assert stats == {"personal_best_replaced": 0.5, "moved_kept": 0.5}
    # the moved second particle's personal best became its better position
    assert [0.5, 0.5] in swarm.personal_best.get("F").tolist()


def test_the_personal_best_rules():
    old = _swarm([[1, 2]], [[0.0]], [[0.0]], [[1, 2]])
    sideways = Population.new(X=np.array([[0.3]]), F=np.array([[2, 1.0]]))  # neither dominates
    for rule, replaced in (("non-dominated", 1.0), ("dominance", 0.0)):
        best = old.personal_best.copy()
        moved = Swarm(sideways, np.zeros((1, 1)), best)
        swarm, stats = Generational(rule)(old, moved, 2)
        assert stats["personal_best_replaced"] == replaced
        assert swarm.particles is sideways  # generational: every particle moves


def test_bare_bones_draws_around_the_midpoint_with_the_distance_as_spread():
    rng = np.random.default_rng(3)
    n = 20000
    X = np.zeros((n, 2))
    best = np.tile([0.0, 0.4], (n, 1))
    leader = np.tile([1.0, 0.4], (n, 1))
    step = BareBones()(X, X, best, leader, 0, 10, rng)
    drawn = X + step
    assert abs(drawn[:, 0].mean() - 0.5) < 0.02 and abs(drawn[:, 0].std() - 1.0) < 0.02
    # where the personal best and the leader agree, the draw is that point
    assert np.all(drawn[:, 1] == 0.4)


def test_the_variant_and_its_options():
    algorithm = make_algorithm("omopso-bb", 20, 2)
    p = algorithm.parameters
    assert (p.variant, p.move, p.survival, p.personal_best_rule) == (
        "bare-bones",
        "bare-bones",
        "elitist",
        "dominance",
    )
    assert p.mutation_probability is None and p.mutated_share == pytest.approx(1 / 6)
    # the paper's variant is untouched: the velocity rule, generational, the paper's pBest rule
    paper = OMOPSO().parameters
    assert (paper.move, paper.survival, paper.personal_best_rule) == (
        "velocity",
        "generational",
        "non-dominated",
    )
    algorithm.setup(get_problem("zdt1"), termination=("n_gen", 2), seed=0)
    assert isinstance(algorithm.move, BareBones)
    assert isinstance(OMOPSO().setup(get_problem("zdt1"), seed=0).move, VelocityRule)
    with pytest.raises(UserError, match="unknown move"):
        OMOPSO(move="jump")
    with pytest.raises(UserError, match="unknown survival"):
        OMOPSO(survival="none")


def _run(seed, n_gen=60, **options):
    algorithm = make_algorithm("omopso-bb", 40, 2, options)
    result = minimize(get_problem("zdt1"), algorithm, ("n_gen", n_gen), seed=seed)
    return result, result.algorithm


def test_omopso_bb_converges_on_zdt1_and_a_seed_fixes_it():
    result, algorithm = _run(0)
    F = result.F
    # ZDT1's front is f2 = 1 - sqrt(f1); after 2,400 evaluations the archive is near it
    gap = F[:, 1] - (1 - np.sqrt(F[:, 0]))
    assert np.median(gap) < 0.1 and len(F) >= 10
    again, _ = _run(0)
    assert np.array_equal(again.F, F)
    other, _ = _run(1)
    assert not np.array_equal(other.F, F)
    report = algorithm.diagnostics()
    assert 0 <= report["moved_kept"] <= 1 and 0 <= report["at_bounds"] <= 1
    assert report["archive_size"] == len(algorithm.archive)
