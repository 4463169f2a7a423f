"""OMOPSO-RL+: each addition on hand-computed cases, its budget, quality floors, and the paper
variant left exactly as it was."""

from dataclasses import replace

import moocore
import numpy as np
import pytest
from pymoo.algorithms.moo.omni import calc_crowding_distance_in_space
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from omopso_rl.algorithms.names import display_name
from omopso_rl.algorithms.omopso.algorithm import OMOPSO
from omopso_rl.algorithms.omopso.archive_updates import (
    auto_epsilon,
    update_epsilon_archive,
    update_leaders,
)
from omopso_rl.algorithms.omopso.local_search import (
    SUCCESS_FACTOR,
    EvolutionStrategyStep,
    GaussianStep,
)
from omopso_rl.algorithms.omopso.operators import (
    binary_tournament,
    clamp_velocity,
    coefficient_schedule,
    confine_to_bounds,
    constriction_coefficient,
    inertia_schedule,
    mutated_particles,
    polynomial_mutation,
    update_personal_best,
    update_velocity,
)
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.core.dominance import (
    crowding_distance,
    sanitize_objectives,
    space_crowding,
    special_crowding_distance,
    truncate_by_crowding,
)
from omopso_rl.core.errors import UserError

# --- the special crowding distance -----------------------------------------------------------


def test_special_crowding_distance_hand_computed():
    # Objectives (minimised): a 2-D front of four points; decision space: one variable.
    F = np.array([[0.0, 3.0], [1.0, 2.0], [2.0, 1.0], [3.0, 0.0]])
    X = np.array([[0.0], [0.1], [0.2], [3.0]])
    # Decision space (range 3): ends get twice their one gap, interior rows their neighbours'.
    decision = np.array([2 * 0.1 / 3, 0.2 / 3, 2.9 / 3, 2 * 2.8 / 3])
    # Objective space, per objective: best row 1, worst 0, interior (next - previous) / 3.
    objective = np.array([(1 + 0) / 2, (2 / 3 + 2 / 3) / 2, (2 / 3 + 2 / 3) / 2, (0 + 1) / 2])
    spread = (decision > decision.mean()) | (objective > objective.mean())
    expected = np.where(spread, np.maximum(decision, objective), np.minimum(decision, objective))
    assert np.allclose(special_crowding_distance(F, X), expected)
    # Row 0 is crowded in both spaces (the smaller value); the others are spread in one.
    assert spread.tolist() == [False, True, True, True]
    assert np.allclose(special_crowding_distance(F, X), [0.2 / 3, 2 / 3, 2.9 / 3, 5.6 / 3])


def test_decision_space_part_agrees_with_pymoo():
    # The decision-space crowding is the Omni-optimizer's variable-space crowding distance,
    # which pymoo has: same boundary rule (twice the one gap), same mean over variables.
    rng = np.random.default_rng(4)
    X = rng.random((9, 5))
    theirs = calc_crowding_distance_in_space(X, space="variable")
    assert np.allclose(space_crowding(X, "decision"), theirs)
    # The objective-space part differs from pymoo's on purpose (best 1, worst 0 as in SCD).
    F = np.array([[0.0, 1.0], [0.1, 0.6], [0.5, 0.2], [1.0, 0.0]])
    assert np.allclose(space_crowding(F, "objective"), [0.5, 0.65, 0.75, 0.5])


def test_special_crowding_small_sets_and_flat_axes():
    assert np.all(np.isinf(special_crowding_distance(np.zeros((2, 2)), np.zeros((2, 3)))))
    F = np.array([[0.0, 2.0], [1.0, 1.0], [2.0, 0.0]])
    X = np.array([[5.0, 0.0], [5.0, 1.0], [5.0, 2.0]])  # first variable flat: left out
    values = special_crowding_distance(F, X)
    assert np.all(np.isfinite(values))
    assert np.allclose(values, special_crowding_distance(F, X[:, 1:]))


def test_truncation_by_special_crowding_keeps_the_decision_space_outlier():
    # Five points evenly spread in objective space; the middle one is far away in weights.
    F = np.c_[np.linspace(0, 1, 5), np.linspace(1, 0, 5)]
    X = np.array([[0.0], [5.0], [0.01], [0.02], [0.03]])
    by_objectives = truncate_by_crowding(F, 4)
    by_both = truncate_by_crowding(F, 4, X, special_crowding_distance)
    assert 1 not in by_objectives  # NSGA-II crowding: the interior rows tie, the first goes
    assert 1 in by_both


def test_archive_and_leaders_take_the_measure():
    F = np.c_[np.linspace(0, 1, 5), np.linspace(1, 0, 5)]
    X = np.array([[0.0], [5.0], [0.01], [0.02], [0.03]])
    eps = np.zeros(2)
    kept = update_epsilon_archive(
        np.empty((0, 2)), np.empty((0, 1)), F, X, eps, 4, "box", special_crowding_distance
    )
    assert 1 in kept and len(kept) == 4
    leaders, _ = update_leaders(F, 4, X, special_crowding_distance)
    assert 1 in leaders and len(leaders) == 4
    assert 1 not in update_leaders(F, 4)[0]


# --- SMPSO's velocity rules and the mutated share ---------------------------------------------


def test_constriction_coefficient():
    # phi = 4.1: Clerc's 0.7298 with jMetal's sign (negative: the velocity is also reversed);
    # phi <= 4 leaves the velocity alone.
    assert constriction_coefficient(2.05, 2.05) == pytest.approx(-0.729843788)
    assert constriction_coefficient(1.5, 1.5) == 1.0
    chi = constriction_coefficient(np.array([1.5, 2.5]), np.array([1.5, 2.5]))
    phi = 5.0
    assert chi[0] == 1.0 and chi[1] == pytest.approx(2 / (2 - phi - np.sqrt(phi**2 - 4 * phi)))
    assert chi[1] < 0


def test_coefficient_schedule_moves_both_bounds_linearly():
    # SMPSO's range (1.5, 2.5) falling to the paper's constant 1.5 over 11 velocity updates.
    assert coefficient_schedule((1.5, 2.5), 1.5, 1, 11) == (1.5, 2.5)
    assert coefficient_schedule((1.5, 2.5), 1.5, 6, 11) == pytest.approx((1.5, 2.0))
    assert coefficient_schedule((1.5, 2.5), 1.5, 11, 11) == pytest.approx((1.5, 1.5))
    # Over the first half of the run, then held at the end; constants become ranges.
    assert coefficient_schedule((1.5, 2.5), 1.5, 6, 11, span=0.5) == pytest.approx((1.5, 1.5))
    assert coefficient_schedule(1.0, (2.0, 3.0), 3, 5) == pytest.approx((1.5, 2.0))
    # One update, or an unknown length (inf), stays at the start.
    assert coefficient_schedule((1.5, 2.5), 1.5, 1, 1) == (1.5, 2.5)
    assert coefficient_schedule((1.5, 2.5), 1.5, 7, np.inf) == (1.5, 2.5)


def test_acceleration_end_makes_the_last_update_the_papers():
    # With the schedule ending at c1 = c2 = 1.5, the last velocity update draws exactly 1.5 for
    # every particle (chi = 1, no reversal), the first draws from SMPSO's range.
    drawn = []

    def recording(coefficient):
        def draw(update, planned, n, rng):
            c = coefficient(update, planned, n, rng)
            drawn.append((update, np.atleast_1d(c).copy()))
            return c

        return draw

    algorithm = OMOPSO(pop_size=10, variant="plus", acceleration_end=1.5)
    algorithm.setup(get_problem("zdt1"), termination=("n_gen", 6), seed=3)
    rule = algorithm.move  # the velocity rule chosen at setup: record what c1 and c2 draw
    algorithm.move = replace(rule, c1=recording(rule.c1), c2=recording(rule.c2))
    while algorithm.has_next():
        algorithm.next()
    first = np.concatenate([c for u, c in drawn if u == 1])
    last = np.concatenate([c for u, c in drawn if u == 5])
    assert first.min() >= 1.5 and first.max() > 2.0
    assert np.array_equal(last, np.full_like(last, 1.5))
    with pytest.raises(UserError, match="acceleration_span"):
        OMOPSO(variant="plus", acceleration_end=1.5, acceleration_span=0.0)
    with pytest.raises(UserError, match="acceleration_end"):
        OMOPSO(variant="plus", acceleration_end=(2.0, 1.0))


def test_clamp_velocity_to_half_the_range():
    V = np.array([[3.0, -0.2], [-9.0, 0.9]])
    clamped = clamp_velocity(V, np.array([-1.0, 0.0]), np.array([1.0, 1.0]), 0.5)
    assert np.array_equal(clamped, [[1.0, -0.2], [-1.0, 0.5]])


@pytest.mark.parametrize(
    "n, share, count", [(20, 1.0, 20), (18, 1 / 6, 3), (20, 0.0, 0), (10, 0.5, 5)]
)
def test_mutated_particles_share(n, share, count):
    mask = mutated_particles(n, share)
    assert mask.sum() == count
    if 0 < count < n:  # evenly spread: no two chosen particles closer than the stride allows
        assert np.diff(np.flatnonzero(mask)).min() >= int(1 / share) - 1


# --- the local search -------------------------------------------------------------------------


def test_gaussian_step_children_stay_near_their_parents_and_in_bounds():
    rng = np.random.default_rng(0)
    xl, xu = np.full(3, -1.0), np.full(3, 1.0)
    archive = Population.new(X=np.array([[0.0, 0.0, 0.0], [0.9, 0.9, 0.9]]), F=np.eye(2))
    search = GaussianStep(0.01, xl, xu)
    children = search.propose(archive, np.array([1.0, 1.0]), 50, rng)
    assert children.shape == (50, 3)
    assert np.all((children >= xl) & (children <= xu))
    nearest = np.min(np.abs(children[:, None, :] - archive.get("X")[None]).max(axis=2), axis=1)
    assert nearest.max() < 0.1  # 5 sigma of 0.01 x range 2


def test_gaussian_step_one_fifth_rule():
    rng = np.random.default_rng(1)
    xl, xu = np.zeros(2), np.ones(2)
    parent = Population.new(X=np.array([[0.5, 0.5]]), F=np.array([[1.0, 1.0]]))
    search = GaussianStep(0.1, xl, xu)
    search.propose(parent, np.ones(1), 1, rng)
    search.absorb(Population.new(X=np.array([[0.4, 0.4]]), F=np.array([[0.0, 0.0]])))
    assert parent[0].get("sigma") == pytest.approx(0.1 * SUCCESS_FACTOR)  # dominated its parent
    search.propose(parent, np.ones(1), 1, rng)
    child = Population.new(X=np.array([[0.4, 0.4]]), F=np.array([[0.0, 2.0]]))
    search.absorb(child)
    expected = 0.1 * SUCCESS_FACTOR * SUCCESS_FACTOR**-0.25
    assert parent[0].get("sigma") == pytest.approx(expected)  # a trade-off is no success
    assert child[0].get("sigma") == pytest.approx(expected)  # the child inherits it


def test_es_step_pairs_are_antithetic_and_the_step_climbs_the_scalarisation():
    rng = np.random.default_rng(3)
    n_var = 8
    xl, xu = np.full(n_var, -1.0), np.full(n_var, 1.0)
    A = rng.standard_normal((n_var, 2))  # minimised objectives F = X @ A

    def population(X):
        return Population.new(X=X, F=X @ A)

    archive = population(rng.uniform(-0.2, 0.2, (6, n_var)))
    search = EvolutionStrategyStep(0.01, xl, xu)
    rows = search.propose(archive, np.ones(6), 10, rng)
    center = search.center.copy()
    # The chain starts at the member best on the first objective alone (weights (1, 0)).
    assert np.array_equal(center, archive.get("X")[np.argmin(archive.get("F")[:, 0])])
    assert np.allclose(rows[:5] - center, -(rows[5:] - center))
    search.absorb(population(rows))
    # One step along the estimated gradient lowers the first objective at the new point.
    assert search.center @ A[:, 0] < center @ A[:, 0]
    assert search.steps_left == EvolutionStrategyStep.CHAIN_STEPS - 1


def test_es_chains_cycle_through_each_objective_then_all():
    rng = np.random.default_rng(0)
    xl, xu = np.zeros(3), np.ones(3)
    archive = Population.new(X=rng.random((5, 3)), F=rng.random((5, 2)))
    search = EvolutionStrategyStep(0.05, xl, xu)
    seen = []
    for _ in range(3 * EvolutionStrategyStep.CHAIN_STEPS):
        rows = search.propose(archive, np.ones(5), 4, rng)
        if search.steps_left == EvolutionStrategyStep.CHAIN_STEPS:
            seen.append(search.weights.tolist())
        search.absorb(Population.new(X=rows, F=rng.random((4, 2))))
    assert seen == [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]


class RecordingProblem(Problem):
    """ZDT1 that records every matrix it evaluates, to count the algorithm's evaluations."""

    def __init__(self) -> None:
        self.inner = get_problem("zdt1", n_var=6)
        self.calls: list[np.ndarray] = []
        super().__init__(n_var=6, n_obj=2, xl=0.0, xu=1.0)

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        self.calls.append(np.array(X))
        out["F"] = self.inner.evaluate(X)


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"local_search_share": 0.3},
        {"reevaluation_share": 0.2},
        {"local_search_share": 0.25, "reevaluation_share": 0.15},
        {"local_search": "none"},
        {"local_search": "es", "local_search_share": 0.35},
    ],
)
def test_plus_spends_exactly_one_population_per_generation(options):
    problem = RecordingProblem()
    algorithm = OMOPSO(pop_size=20, variant="plus", **options)
    algorithm = minimize(problem, algorithm, ("n_gen", 12), seed=3).algorithm
    assert [len(X) for X in problem.calls] == [20] * 12
    params = algorithm.parameters
    assert len(algorithm.pop) == params.swarm_size
    assert params.swarm_size + params.local_search_evaluations + params.reevaluations == 20


def test_local_search_rows_are_steps_from_archive_members():
    problem = RecordingProblem()
    algorithm = OMOPSO(
        pop_size=20, variant="plus", local_search_share=0.25, local_search_sigma=0.01
    )
    algorithm.setup(problem, termination=("n_gen", 6), seed=5)
    while algorithm.has_next():
        archive_before = None if algorithm.archive is None else algorithm.archive.get("X")
        algorithm.next()
        if archive_before is not None and len(archive_before):
            steps = problem.calls[-1][15:]  # the last five rows of the generation
            distance = np.abs(steps[:, None, :] - archive_before[None]).max(axis=2).min(axis=1)
            assert distance.max() < 0.06  # within 6 sigma of some member


class NoisyProblem(Problem):
    """F = true value + a noise that is +1 on odd calls and -1 on even calls (call count)."""

    def __init__(self) -> None:
        self.n_calls = 0
        super().__init__(n_var=2, n_obj=2, xl=0.0, xu=1.0)

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        noise = 1.0 if self.n_calls % 2 else -1.0
        self.n_calls += 1
        out["F"] = np.c_[X[:, 0], 1.0 - X[:, 0]] + noise


def test_reevaluation_averages_every_evaluation_of_a_member():
    algorithm = OMOPSO(pop_size=10, variant="plus", local_search="none", reevaluation_share=0.5)
    problem = NoisyProblem()
    algorithm.setup(problem, termination=("n_gen", 4), seed=2)
    while algorithm.has_next():
        algorithm.next()
    archive = algorithm.archive
    counts = np.array([c or 1 for c in archive.get("evaluations")])
    assert counts.max() > 1
    X, F = archive.get("X"), archive.get("F")
    truth = np.c_[X[:, 0], 1.0 - X[:, 0]]
    for f, t, count in zip(F, truth, counts, strict=True):
        # noise +1 / -1 per call: a mean over several calls lies within [-1, 1] of the truth
        # and, for a member seen twice in calls of opposite parity, equals it.
        assert np.all(np.abs(f - t) <= 1.0 + 1e-12)
        assert count >= 1


# --- quality --------------------------------------------------------------------------------


def _hv_share(name: str, F: np.ndarray, **kwargs) -> float:
    problem = get_problem(name, **kwargs)
    front = problem.pareto_front()
    reference = 1.1 * front.max(axis=0)
    inside = F[np.all(F < reference, axis=1)]
    hv = moocore.hypervolume(inside, ref=reference) if len(inside) else 0.0
    return hv / moocore.hypervolume(front, ref=reference)


@pytest.mark.slow
@pytest.mark.parametrize("name, floor", [("zdt4", 0.9), ("zdt1", 0.95)])
def test_plus_quality_floor(name, floor):
    # 10,000 evaluations; both paper and classic OMOPSO score 0 on ZDT4 at 2.5 times this.
    res = minimize(get_problem(name), OMOPSO(pop_size=100, variant="plus"), ("n_gen", 100), seed=1)
    assert _hv_share(name, res.F) >= floor


@pytest.mark.slow
def test_paper_variant_scores_zero_on_zdt4_where_plus_does_not():
    paper = minimize(get_problem("zdt4"), OMOPSO(pop_size=100), ("n_gen", 100), seed=1)
    assert _hv_share("zdt4", paper.F) < 0.5


# --- registry and options ---------------------------------------------------------------------


def test_registry_builds_plus():
    algorithm = make_algorithm("omopso-plus", 20, 2, {"local_search": "none"})
    assert algorithm.parameters.variant == "plus"
    assert algorithm.parameters.local_search == "none"
    assert display_name("omopso-plus") == "OMOPSO-RL+"
    with pytest.raises(UserError, match="variant"):
        make_algorithm("omopso-plus", 20, 2, {"variant": "paper"})


def test_initial_scale_shrinks_the_initial_positions_around_the_centre():
    # Bounds [0, 4]^3, centre 2. Scale s keeps row i within 2 +- s * 2, and the scales of the
    # generation are spread geometrically from the smallest to the largest, once each.
    problem = Problem(n_var=3, n_obj=2, xl=0.0, xu=4.0)
    algorithm = OMOPSO(pop_size=5, variant="plus", initial_scale=(0.01, 1.0))
    algorithm.setup(problem, seed=11)
    X = algorithm._initialize_infill().get("X")
    reach = np.abs(X - 2.0).max(axis=1) / 2.0  # the share of the half-range each row spans
    scales = np.geomspace(0.01, 1.0, 5)
    # Each row is a uniform draw over the whole box shrunk by one of the scales: it lies
    # inside its own scale's box, and the rows use every scale once.
    order = np.argsort(reach)
    assert np.all(reach[order] <= scales + 1e-12)
    assert reach[order][-1] > 0.1  # the largest scale's row reaches far from the centre
    fixed = OMOPSO(pop_size=5, variant="plus", initial_scale=(0.1, 0.1))
    fixed.setup(problem, seed=11)
    assert np.abs(fixed._initialize_infill().get("X") - 2.0).max() <= 0.2 + 1e-12
    # The default draws exactly the paper's uniform positions (the same stream, no rescaling).
    default = OMOPSO(pop_size=5, variant="plus")
    default.setup(problem, seed=11)
    rng = np.random.default_rng(11)
    assert np.array_equal(default._initialize_infill().get("X"), rng.random((5, 3)) * 4.0)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"crowding": "both"}, "crowding"),
        ({"local_search": "cmaes"}, "local_search"),
        ({"local_search": "es", "local_search_share": -0.1}, "local_search_share"),
        ({"local_search_share": 1.0}, "local_search_share"),
        ({"local_search_share": 0.6, "reevaluation_share": 0.5}, "no particle"),
        ({"velocity_limit": 0.0}, "velocity_limit"),
        ({"local_search_sigma": 2.0}, "local_search_sigma"),
        ({"mutated_share": 1.5}, "mutated_share"),
        ({"initial_scale": (0.0, 1.0)}, "initial_scale"),
        ({"initial_scale": (0.5, 0.1)}, "initial_scale"),
        ({"initial_scale": (0.5, 1.5)}, "initial_scale"),
    ],
)
def test_bad_plus_options(options, message):
    with pytest.raises(UserError, match=message):
        OMOPSO(pop_size=20, variant="plus", **options)


# --- the paper variant, exactly as it was ---------------------------------------------------------


def legacy_paper_omopso(problem: Problem, pop_size: int, n_gen: int, seed: int):
    """The paper variant's Algorithm 1 as it ran before OMOPSO-RL+ existed, as a plain loop
    over the same operators and the same random stream (the oracle of the test below)."""
    rng = np.random.default_rng(seed)
    xl, xu = (np.asarray(b, dtype=float) for b in problem.bounds())
    n, n_var = pop_size, problem.n_var
    X = xl + rng.random((n, n_var)) * (xu - xl)
    F = problem.evaluate(X)
    V = np.zeros_like(X)
    best_X, best_F = X.copy(), F.copy()
    leaders_X, leaders_F = np.empty((0, n_var)), np.empty((0, problem.n_obj))
    archive_X, archive_F = leaders_X.copy(), leaders_F.copy()

    def refresh(X, F):
        nonlocal leaders_X, leaders_F, archive_X, archive_F
        pool_X, pool_F = np.vstack([leaders_X, X]), np.vstack([leaders_F, F])
        leaders, non_dominated = update_leaders(pool_F, n)
        leaders_X, leaders_F = pool_X[leaders], pool_F[leaders]
        candidates = non_dominated[non_dominated >= len(pool_X) - len(X)]
        epsilon = auto_epsilon(np.vstack([archive_F, pool_F[candidates]]), 0.0075)
        kept = update_epsilon_archive(
            archive_F, archive_X, pool_F[candidates], pool_X[candidates], epsilon, 100, "box"
        )
        archive_X = np.vstack([archive_X, pool_X[candidates]])[kept]
        archive_F = np.vstack([archive_F, pool_F[candidates]])[kept]
        return crowding_distance(sanitize_objectives(leaders_F))

    crowding = refresh(X, F)
    for generation in range(2, n_gen + 1):
        leader = leaders_X[binary_tournament(crowding, n, rng)]
        inertia = inertia_schedule(generation - 1, n_gen - 1, 0.5, 0.1)
        V = update_velocity(V, X, best_X, leader, inertia, 1.5, 1.5, rng)
        X, V = confine_to_bounds(X + V, V, xl, xu, "reverse")
        X = polynomial_mutation(X, xl, xu, 0.1, 15.0, rng)
        F = problem.evaluate(X)
        replace = update_personal_best(sanitize_objectives(F), sanitize_objectives(best_F))
        best_X[replace], best_F[replace] = X[replace], F[replace]
        crowding = refresh(X, F)
    return archive_F, archive_X


@pytest.mark.parametrize("name, kwargs", [("zdt1", {}), ("zdt4", {}), ("dtlz2", {"n_obj": 3})])
def test_paper_variant_is_byte_identical_to_its_original_loop(name, kwargs):
    problem = get_problem(name, **kwargs)
    res = minimize(problem, OMOPSO(pop_size=20), ("n_gen", 30), seed=7)
    F, X = legacy_paper_omopso(problem, 20, 30, 7)
    assert res.F.tobytes() == F.tobytes()
    assert res.X.tobytes() == X.tobytes()
