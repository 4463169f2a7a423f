"""The panel's algorithms: MOPSO-CD, CMOPSO, SPEA2, AGE-MOEA-II, COMO-CMA-ES and CMA-ES-WS.

Budgets are counted by real pymoo test problems that record every matrix they are given;
determinism is checked on a real MO-Gymnasium environment with one and two evaluation workers;
quality on ZDT1 and DTLZ2, whose fronts are known.
"""

from __future__ import annotations

import moocore
import numpy as np
import pytest
from pymoo.algorithms.moo.mopso_cd import MOPSO_CD

from omopso_rl.algorithms.cmaes import (
    NEVER_STOP,
    kernel_count,
    reference_point,
    split,
    weighted_sum_count,
)
from omopso_rl.algorithms.names import display_name
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.algorithms.swarms import EvaluationBudget
from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.core.testproblems import TestProblem
from omopso_rl.run.runner import RunSpec, run

NEW = ["mopso-cd", "cmopso", "spea2", "agemoea2", "como-cmaes", "cmaes-ws"]
BI_OBJECTIVE_ONLY = {"como-cmaes"}


class Recording(TestProblem):
    """A pymoo test problem that records the number of rows of every matrix it evaluates."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.batches: list[int] = []

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        self.batches.append(len(np.atleast_2d(X)))
        super()._evaluate(X, out, *args, **kwargs)


def _step(algorithm, problem, termination, seed=1) -> None:
    algorithm.setup(problem, termination=termination, seed=seed, verbose=False)
    while algorithm.has_next():
        algorithm.next()


def test_registry_names_and_display_names():
    assert [display_name(n) for n in NEW] == [
        "MOPSO-CD",
        "CMOPSO",
        "SPEA2",
        "AGE-MOEA-II",
        "COMO-CMA-ES",
        "CMA-ES-WS",
    ]


# --- budgets ------------------------------------------------------------------------------------


def test_pymoo_mopso_cd_evaluates_its_first_swarm_twice():
    """Why the registry wraps it: pymoo's own MOPSO-CD spends one swarm more than its budget."""
    problem = Recording("zdt1")
    _step(MOPSO_CD(pop_size=5), problem, ("n_gen", 3))
    assert problem.batches == [5, 5, 5, 5]


@pytest.mark.slow
@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("problem_name", ["zdt1", "dtlz2"])
def test_every_generation_evaluates_pop_size(name, problem_name):
    problem = Recording(problem_name)
    if name in BI_OBJECTIVE_ONLY and problem.n_obj > 2:
        pytest.skip("bi-objective")
    _step(make_algorithm(name, 7, problem.n_obj), problem, ("n_gen", 5))
    assert problem.batches == [7] * 5
    assert problem.counts()["evaluations"] == 35


def test_mopso_cd_stops_on_the_problems_evaluation_count():
    problem = Recording("zdt1")
    algorithm = make_algorithm("mopso-cd", 6, 2)
    _step(algorithm, problem, EvaluationBudget(17))
    assert problem.batches == [6, 6, 5]  # the last generation is cut to the budget
    assert problem.n_evaluations == 17


@pytest.mark.slow
@pytest.mark.parametrize("name", NEW)
def test_runs_count_evaluations_episodes_and_steps(name):
    record = run(
        RunSpec(
            env_id="deep-sea-treasure-v0",
            algorithm=name,
            pop_size=6,
            generations=3,
            episodes=2,
            max_episode_steps=5,
            seed=4,
            held_out_episodes=0,
        )
    )
    evaluations = 6 * np.arange(1, 5)
    np.testing.assert_array_equal(record.history["evaluations"], evaluations)
    np.testing.assert_array_equal(record.history["episodes"], 2 * evaluations)
    assert np.all(record.history["steps"] <= 5 * 2 * evaluations)
    assert record.config["evaluation_calls"] == 4


# --- determinism --------------------------------------------------------------------------------


def _front(name, seed, workers):
    spec = RunSpec(
        env_id="deep-sea-treasure-v0",
        algorithm=name,
        pop_size=6,
        generations=2,
        episodes=1,
        max_episode_steps=20,
        seed=seed,
        workers=workers,
        held_out_episodes=0,
    )
    record = run(spec)
    return record.front, record.weights


@pytest.mark.slow
@pytest.mark.parametrize("name", NEW)
def test_same_seed_same_front_on_one_and_two_workers(name):
    front, weights = _front(name, 1, 1)
    np.random.seed(12345)  # noqa: NPY002 (numpy's global state plays no part)
    again, again_weights = _front(name, 1, 2)
    np.testing.assert_array_equal(front, again)
    np.testing.assert_array_equal(weights, again_weights)
    _, other = _front(name, 2, 1)
    assert other.shape != weights.shape or not np.array_equal(other, weights)


# --- CMA-ES settings ----------------------------------------------------------------------------


def test_budget_split_and_default_counts():
    assert split(20, 5) == [4, 4, 4, 4, 4]
    assert split(7, 3) == [3, 2, 2]
    assert weighted_sum_count(20, 2) == 5 and weighted_sum_count(4, 2) == 2
    assert weighted_sum_count(20, 6) == 6 and weighted_sum_count(3, 2) == 1
    assert weighted_sum_count(6, 4) == 1  # fewer than 2 x 4 candidates: one, equal weights
    assert kernel_count(20) == 4 and kernel_count(6) == 2 and kernel_count(4) == 1


def test_cma_instances_share_the_generation():
    ws = make_algorithm("cmaes-ws", 10, 2)
    _step(ws, Recording("zdt1"), ("n_gen", 2))
    assert [es.popsize for es in ws.instances] == [5, 5]
    assert sorted(map(tuple, ws.weights)) == [(0.0, 1.0), (1.0, 0.0)]
    como = make_algorithm("como-cmaes", 10, 2, {"n_kernels": 3})
    _step(como, Recording("zdt1"), ("n_gen", 2))
    assert [k.popsize for k in como.moes] == [3, 2, 2]  # 3 incumbents + 7 offspring
    for option, value in NEVER_STOP.items():
        assert como.moes[0].opts[option] == value


def test_cma_instances_start_at_the_centre_with_a_fraction_of_the_width():
    algorithm = make_algorithm("cmaes-ws", 6, 2, {"sigma0": 0.1})
    problem = TestProblem("zdt4")  # x1 in [0, 1], the others in [-5, 5]
    algorithm.setup(problem, termination=("n_gen", 1), seed=0, verbose=False)
    es = algorithm.instances[0]
    np.testing.assert_allclose(es.mean, (problem.xl + problem.xu) / 2)
    np.testing.assert_allclose(es.sigma * es.sigma_vec.scaling, 0.1 * (problem.xu - problem.xl))


def test_como_reference_point_is_the_first_nadir_plus_a_margin():
    F = np.array([[0.0, 4.0], [1.0, 2.0], [3.0, 2.0], [np.inf, 0.0]])
    np.testing.assert_allclose(reference_point(F), [3.3, 4.2])
    flat = np.array([[5.0, -3.0], [5.0, -1.0]])
    np.testing.assert_allclose(reference_point(flat), [5.5, -0.8])
    algorithm = make_algorithm("como-cmaes", 6, 2)
    problem = Recording("zdt1")
    _step(algorithm, problem, ("n_gen", 1))
    first = problem.inner.evaluate(algorithm.pop.get("X"), return_values_of=["F"])
    np.testing.assert_allclose(algorithm.moes.reference_point, reference_point(first))


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("como-cmaes", {}, "bi-objective"),
        ("cmaes-ws", {"n_weights": 11}, "n_weights must be at most"),
        ("cmaes-ws", {"sigma0": 0.0}, "sigma0"),
        ("cmaes-ws", {"n_weights": 2, "n_obj": 3}, "at least the 3 objectives"),
        ("mopso-cd", {"archive_size": 0}, "archive_size"),
        ("cmopso", {"mutation_rate": 2.0}, "mutation_rate"),
        ("spea2", {"crossover": 1}, "unknown option"),
    ],
)
def test_bad_settings_are_one_line_errors(name, options, message):
    n_obj = options.pop("n_obj", 3 if name == "como-cmaes" else 2)
    with pytest.raises(UserError, match=message):
        make_algorithm(name, 20, n_obj, options)


def test_como_cmaes_on_three_objectives_is_refused_before_the_study_starts(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(
        "[study]\nseed = 1\nenvironments = ['deep-sea-treasure-v0', 'mo-mountaincar-v0']\n"
        "algorithms = ['nsga2', 'como-cmaes']\ntrials = 1\n"
        "[run]\npop_size = 6\ngenerations = 1\nepisodes = 1\nmax_episode_steps = 5\n"
    )
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out)]) != 0
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "bi-objective" in error
    assert not (out / "runs").exists()


def test_no_files_are_left_by_cma_or_comocma(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("cmaes-ws", "como-cmaes"):
        _step(make_algorithm(name, 6, 2), TestProblem("zdt1"), ("n_gen", 3))
    assert list(tmp_path.iterdir()) == []


# --- quality on known fronts ---------------------------------------------------------------------

# (algorithm, problem, generations after the first, HV floor). HV with the reference point 1.1 x
# the true nadir ((1, 1) for ZDT1, (1, 1, 1) for DTLZ2); the true fronts score 0.874 (ZDT1) and
# 0.757 (DTLZ2), and uniform random search with the same budget 0 (ZDT1) and 0.24 (DTLZ2). Each
# floor lies above that and well below what the algorithm reaches with seeds 0 and 1 (comments).
FLOORS = [
    ("mopso-cd", "zdt1", 99, 0.5),  # 0.86, 0.84
    ("cmopso", "zdt1", 99, 0.04),  # 0.083, 0.151
    ("spea2", "dtlz2", 49, 0.33),  # 0.43, 0.44
    ("agemoea2", "dtlz2", 49, 0.45),  # 0.59, 0.58
    ("como-cmaes", "zdt1", 99, 0.1),  # 0.28, 0.25
    ("cmaes-ws", "zdt1", 99, 0.1),  # 0.28, 0.36
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "problem_name", "generations", "floor"), FLOORS)
def test_quality_floor_on_a_known_front(name, problem_name, generations, floor):
    problem = TestProblem(problem_name)
    algorithm = make_algorithm(name, 20, problem.n_obj)
    _step(algorithm, problem, ("n_gen", generations + 1), seed=0)
    reference = np.full(problem.n_obj, 1.1)
    F = algorithm.opt.get("F")
    assert moocore.hypervolume(F, ref=reference) > floor
    rng = np.random.default_rng(0)  # random search with the same budget: no HV at all
    X = rng.uniform(problem.xl, problem.xu, (20 * (generations + 1), problem.n_var))
    random = problem.inner.evaluate(X, return_values_of=["F"])
    assert moocore.hypervolume(random, ref=reference) < floor


def test_agemoea2_distances_match_pymoos_and_survive_a_zero_norm():
    from pymoo.algorithms.moo.age2 import AGEMOEA2Survival

    from omopso_rl.algorithms.baselines import GuardedAGEMOEA2Survival, manifold_distances

    rng = np.random.default_rng(0)
    for p in (1.0, 0.5, 2.0, 7.3):  # both of pymoo's branches: near 1, and through midpoints
        front = rng.uniform(0.0, 1.0, (12, 3))
        pymoos = AGEMOEA2Survival.pairwise_distances(front, p)
        np.testing.assert_allclose(manifold_distances(front, p), pymoos, rtol=1e-9, atol=1e-12)
        assert np.array_equal(GuardedAGEMOEA2Survival.pairwise_distances(front, p), pymoos)
    front = rng.uniform(0.1, 1.0, (6, 2))
    front[2] = 0.0  # a normalised member at the origin: its p-norm is 0
    with pytest.raises(ZeroDivisionError):
        AGEMOEA2Survival.pairwise_distances(front, 2.0)
    distances = GuardedAGEMOEA2Survival.pairwise_distances(front, 2.0)
    assert np.isfinite(distances).all() and np.allclose(distances, distances.T)
    others = np.delete(np.arange(6), 2)
    np.testing.assert_allclose(
        distances[np.ix_(others, others)],
        AGEMOEA2Survival.pairwise_distances(front[others], 2.0),
        rtol=1e-9,
    )


@pytest.mark.slow  # 80 generations of 100 on ZDT2
def test_agemoea2_runs_past_pymoos_zero_division_on_zdt2():
    # pymoo's AGE-MOEA-II stops with ZeroDivisionError in generation 76 of this run
    algorithm = make_algorithm("agemoea2", 100, 2)
    problem = TestProblem("zdt2")
    _step(algorithm, problem, ("n_gen", 80), seed=0)
    assert algorithm.n_gen == 81 and problem.n_evaluations == 8000
    # its front here scores 0.07 (the true front 0.54); uniform random search with the same
    # budget scores nothing
    reference = np.full(2, 1.1)
    assert moocore.hypervolume(algorithm.opt.get("F"), ref=reference) > 0.03
    X = np.random.default_rng(0).uniform(problem.xl, problem.xu, (8000, problem.n_var))
    random = problem.inner.evaluate(X, return_values_of=["F"])
    assert moocore.hypervolume(random, ref=reference) < 0.03


# --- sensitivity analysis ------------------------------------------------------------------------


def test_a_sensitivity_analysis_takes_the_panels_options(tmp_path):
    from omopso_rl.sensitivity.file import load

    path = tmp_path / "panel.toml"
    path.write_text(
        "[sensitivity]\nseed = 1\nalgorithms = ['cmaes-ws', 'como-cmaes']\nenvironments = ['zdt1']\n"
        "method = 'morris'\ntrajectories = 2\nlevels = 4\nreplicates = 1\n"
        "[run]\nevaluations = 60\n[parameters]\npop_size = [6, 12]\nsigma0 = [0.05, 0.5]\n"
    )
    sensitivity = load(path)
    assert sensitivity.names == ["pop_size", "sigma0"]
    pop_size, options = sensitivity.options_at("como-cmaes", [9.0, 0.3])
    assert pop_size == 9 and options == {"sigma0": 0.3}
    job = next(j for j in sensitivity.jobs() if j.algorithm == "cmaes-ws")
    spec = sensitivity.spec(job)
    assert spec.generations == 60 // spec.pop_size - 1
    record = run(spec)
    assert record.history["evaluations"][-1] == (spec.generations + 1) * spec.pop_size
    bad = path.read_text().replace("sigma0 = [0.05, 0.5]", "archive_size = [10, 20]")
    path.write_text(bad)
    with pytest.raises(UserError, match="archive_size"):
        load(path)


@pytest.mark.slow  # two searches of 60 generations
def test_cmopso_draws_its_elite_tournaments_from_the_run_seed():
    # pymoo's CMOPSO truncates its elite archive by tournaments drawn from a fresh, unseeded
    # generator: the same seed gave another front every time (HV 0.15, 0.007, 0.13 here).
    fronts = []
    for _ in range(2):
        algorithm = make_algorithm("cmopso", 20, 2)
        _step(algorithm, TestProblem("zdt1"), ("n_gen", 60), seed=0)
        fronts.append(algorithm.opt.get("F"))
    np.testing.assert_array_equal(fronts[0], fronts[1])
