"""The hybrid move (bare-bones draws beside the velocity rule), the elitist share of the swarm's
slots and the leaders drawn from the ε-archive or the elitist slots: options of every OMOPSO
variant; OMOPSO-H, the variant made of them."""

import math

import numpy as np
import pytest
from pymoo.core.population import Population
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from omopso_rl.algorithms.names import display_name
from omopso_rl.algorithms.omopso.algorithm import OMOPSO
from omopso_rl.algorithms.omopso.archive import LeaderDraw, archive_leaders, swarm_leaders
from omopso_rl.algorithms.omopso.operators import elitist_share_at
from omopso_rl.algorithms.omopso.parameters import OMOPSOParameters
from omopso_rl.algorithms.omopso.survival import Elitist, Swarm
from omopso_rl.algorithms.omopso.velocity import BareBones, Hybrid, velocity_rule
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.core.errors import UserError

XL, XU = np.zeros(3), np.ones(3)


def _moves(seed=4, n=200):
    rng = np.random.default_rng(seed)
    X, V = rng.random((n, 3)), rng.normal(0, 0.1, (n, 3))
    best, leader = rng.random((n, 3)), rng.random((n, 3))
    return V, X, best, leader


def _rule():
    return velocity_rule(OMOPSOParameters.for_variant("plus"), XL, XU)


def _both(seed=9):
    """The bare-bones draw and the velocity move a hybrid draws, in its order, on one stream."""
    rng = np.random.default_rng(seed)
    drawn = BareBones()(*_moves(), 1, 10, rng)
    moved = _rule()(*_moves(), 1, 10, rng)
    return drawn, moved


@pytest.mark.parametrize(("share", "which"), [(1.0, 0), (0.0, 1)])
def test_a_hybrid_of_one_kind_is_that_move(share, which):
    expected = _both()[which]
    got = Hybrid(_rule(), share, "particle")(*_moves(), 1, 10, np.random.default_rng(9))
    assert np.array_equal(got, expected)


@pytest.mark.parametrize("choice", ["particle", "weight"])
def test_a_hybrid_mixes_the_moves_per_particle_or_per_weight(choice):
    drawn, moved = _both()
    got = Hybrid(_rule(), 0.3, choice)(*_moves(), 1, 10, np.random.default_rng(9))
    from_draw = got == drawn
    assert np.all(from_draw | (got == moved))
    assert abs(from_draw.mean() - 0.3) < 0.06
    whole_rows = np.all(from_draw.all(axis=1) | (~from_draw).all(axis=1))
    assert whole_rows == (choice == "particle")


def test_by_slot_the_elitist_slots_draw_and_the_others_take_the_velocity():
    drawn, moved = _both()
    got = Hybrid(_rule(), 0.5, "slots", 0.75)(*_moves(), 1, 10, np.random.default_rng(9))
    assert np.array_equal(got[:150], drawn[:150]) and np.array_equal(got[150:], moved[150:])


def _swarm(F, X, V):
    F, X = np.asarray(F, float), np.asarray(X, float)
    return Swarm(Population.new(X=X, F=F), np.asarray(V, float), Population.new(X=X, F=F))


def test_the_elitist_share_keeps_the_best_in_its_slots_and_moves_the_others():
    old = _swarm(
        [[1, 1], [4, 4], [2, 2], [3, 3]], [[0.0], [0.1], [0.2], [0.3]], [[1], [2], [3], [4]]
    )
    # slot 0 moved to a worse place, slot 1 to a better one; slots 2 and 3 moved to worse ones
    F = np.array([[5, 5], [0.5, 0.5], [9, 9], [8, 8.0]])
    moved = Swarm(
        Population.new(X=np.array([[0.5], [0.6], [0.7], [0.8]]), F=F),
        np.array([[-1.0], [-2.0], [-3.0], [-4.0]]),
        old.personal_best,
    )
    swarm, stats = Elitist("dominance", 0.5)(old, moved, 2)
    # slots 0-1: the best two of old[:2] and moved[:2]; slots 2-3: their moved particles
    assert swarm.particles.get("F").tolist() == [[0.5, 0.5], [1, 1], [9, 9], [8, 8]]
    assert swarm.velocity[:, 0].tolist() == [-2.0, 1.0, -3.0, -4.0]
    assert stats["moved_kept"] == 0.75
    # the whole swarm elitist: the best four of all eight
    swarm, _ = Elitist("dominance", 1.0)(old, moved, 2)
    assert sorted(swarm.particles.get("F").tolist()) == [[0.5, 0.5], [1, 1], [2, 2], [3, 3]]


def test_the_leaders_are_drawn_from_the_archive_or_the_leaders():
    leaders = Population.new(X=np.zeros((2, 1)), F=np.array([[0, 1], [1, 0.0]]))
    archive = Population.new(X=np.ones((3, 1)), F=np.array([[0, 2], [1, 1], [2, 0.0]]))
    crowding = np.array([5.0, 6.0])

    def measure(members):
        return np.arange(len(members), dtype=float)

    assert swarm_leaders(leaders, crowding, archive, measure) == (leaders, crowding)
    pool, values = archive_leaders(leaders, crowding, archive, measure)
    assert pool is archive and values.tolist() == [0, 1, 2]
    # before any member reached the archive, the leaders stand in
    assert archive_leaders(leaders, crowding, Population.empty(), measure)[0] is leaders


def test_leaders_from_the_archive_change_the_run():
    def run(source):
        algorithm = OMOPSO(40, leader_source=source)
        return minimize(get_problem("zdt1"), algorithm, ("n_gen", 15), seed=0).F

    assert not np.array_equal(run("archive"), run("leaders"))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"move": "jump"}, "unknown move 'jump'"),
        ({"bare_bones_share": 1.5}, "bare_bones_share must lie in \\[0, 1\\], got 1.5"),
        ({"hybrid_choice": "row"}, "unknown hybrid choice 'row'"),
        ({"elitist_share": 0.0}, "elitist_share must lie in \\(0, 1\\], got 0.0"),
        ({"leader_source": "swarm"}, "unknown leader source 'swarm'"),
        ({"elitist_share_end": 1.5}, "elitist_share_end must lie in \\(0, 1\\], got 1.5"),
        ({"elitist_share_span": 0.0}, "elitist_share_span must lie in \\(0, 1\\], got 0.0"),
    ],
)
def test_bad_values_are_one_line_errors(options, message):
    with pytest.raises(UserError, match=message) as error:
        OMOPSO(**options)
    assert "\n" not in str(error.value)


def test_the_elitist_slots_draw_leaders_from_their_own_first_front():
    algorithm = OMOPSO(10, leader_source="slots", elitist_share=0.6)
    algorithm.setup(get_problem("zdt1"), termination=("n_gen", 3), seed=2)
    algorithm.next()
    algorithm.next()
    elite = algorithm.pop[:6]
    F = elite.get("F")
    front = [
        i
        for i in range(6)
        if not any((F[j] <= F[i]).all() and (F[j] < F[i]).any() for j in range(6))
    ]
    leader = algorithm.draw_leaders(
        algorithm.leaders,
        algorithm.leaders_crowding,
        algorithm.archive,
        algorithm.pop,
        np.random.default_rng(0),
    )
    own = elite.get("X")[front]
    assert all((own == row).all(axis=1).any() for row in leader[:6])
    everyone = algorithm.leaders.get("X")
    assert all((everyone == row).all(axis=1).any() for row in leader[6:])


def test_gated_leaders_enter_the_elitist_pool_only_where_they_dominate_a_member():
    # elitist slots 0-1 (their front: both), velocity slots 2-3; the leaders: one point that
    # dominates slot 1, one the front does not dominate but that dominates none of it
    swarm = Population.new(
        X=np.array([[0.0], [1.0], [2.0], [3.0]]), F=np.array([[1, 3], [3, 1], [0, 9], [9, 0.0]])
    )
    leaders = Population.new(X=np.array([[4.0], [5.0]]), F=np.array([[2, 0.5], [0.5, 5.0]]))
    # a crowding of zeros: the tournaments draw uniformly from each pool
    many = [
        LeaderDraw("gated", 0.5, _Measure())(
            leaders, np.zeros(2), Population.empty(), swarm, np.random.default_rng(seed)
        )
        for seed in range(20)
    ]
    elitist = {float(x) for leader in many for x in leader[:2, 0]}
    assert elitist == {0.0, 4.0}  # slot 1 pushed out, leader 1 kept out
    others = {float(x) for leader in many for x in leader[2:, 0]}
    assert others == {4.0, 5.0}  # the velocity slots draw from the leaders


def test_the_elitist_share_moves_to_its_end_over_its_span():
    assert elitist_share_at(0.9, None, 0.5, 20, 26) == 0.9
    assert elitist_share_at(0.9, 1.0, 0.5, 1, 26) == pytest.approx(0.9)
    assert elitist_share_at(0.9, 1.0, 0.5, 7, 26) == pytest.approx(0.95)
    assert elitist_share_at(0.9, 1.0, 0.5, 13, 26) == pytest.approx(1.0)
    assert elitist_share_at(0.9, 1.0, 0.5, 25, 26) == pytest.approx(1.0)


def test_with_the_schedule_every_slot_is_elitist_and_bare_bones_late_in_the_run():
    algorithm = OMOPSO(20, "hybrid", elitist_share_end=1.0, elitist_share_span=0.5)
    algorithm.setup(get_problem("zdt1"), termination=("n_gen", 11), seed=3)
    kept = []
    for _ in range(11):
        algorithm.next()
        kept.append(algorithm._share)
    assert kept[1] == pytest.approx(0.9) and kept[-1] == 1.0
    # late, the hybrid move draws bare-bones for all 20 slots
    move = algorithm.move
    rng = np.random.default_rng(0)
    X = algorithm.pop.get("X")
    best = algorithm.personal_best.get("X")
    leader = algorithm.leaders.get("X")[: len(X)]
    leader = np.resize(leader, X.shape)
    drawn = BareBones()(algorithm.velocity, X, best, leader, 10, 11, np.random.default_rng(0))
    got = move(algorithm.velocity, X, best, leader, 10, 11, rng)
    assert np.array_equal(got, drawn)
    early = move(algorithm.velocity, X, best, leader, 1, 11, np.random.default_rng(0))
    assert np.array_equal(early[:18], drawn[:18]) and not np.array_equal(early[18:], drawn[18:])


def test_the_variant_and_its_registry_entry():
    algorithm = make_algorithm("omopso-h", 20, 2)
    p = algorithm.parameters
    assert (p.variant, p.move, p.hybrid_choice, p.survival, p.elitist_share) == (
        "hybrid",
        "hybrid",
        "slots",
        "elitist",
        0.9,
    )
    assert p.personal_best_rule == "dominance" and p.archive_capacity == math.inf
    assert p.constriction and p.c1 == (1.5, 2.5) and p.mutated_share == pytest.approx(1 / 6)
    assert display_name("omopso-h") == "OMOPSO-H"
    algorithm.setup(get_problem("zdt1"), termination=("n_gen", 2), seed=0)
    assert isinstance(algorithm.move, Hybrid) and isinstance(algorithm.survival, Elitist)
    # OMOPSO-BB is untouched: every slot elitist, bare-bones draws, the paper's archive
    bb = make_algorithm("omopso-bb", 20, 2).parameters
    assert (bb.move, bb.elitist_share, bb.archive_capacity) == ("bare-bones", 1.0, 100)


class _Measure:
    """A crowding of zeros over one variable and two objectives (a uniform tournament)."""

    n_var, n_obj = 1, 2

    def __call__(self, members):
        return np.zeros(len(members))


def _zdt4_gap(name, seed):
    F = minimize(get_problem("zdt4"), make_algorithm(name, 100, 2), ("n_gen", 100), seed=seed).F
    return float(np.median(F[:, 1] - (1 - np.sqrt(F[:, 0]))))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_velocity_slots_take_the_swarm_across_zdt4_s_local_fronts(seed):
    # 10,000 evaluations: OMOPSO-H on the front (median gap 0.005 and 0.002), OMOPSO-BB's fully
    # elitist swarm on a local front (4.7 and 8.2)
    assert _zdt4_gap("omopso-h", seed) < 0.05
    assert _zdt4_gap("omopso-bb", seed) > 1.0
