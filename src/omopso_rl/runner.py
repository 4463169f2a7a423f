"""One run: an algorithm on a MORL problem, recorded generation by generation.

This module computes and returns a :class:`~omopso_rl.runfolder.RunRecord`; writing it is
left to the caller (``runfolder.write_run``), so that a study's workers (local or on a Ray
cluster) send results back to the one process that writes them.

The front of a run, at every generation and for every algorithm alike, is the non-dominated
subset of the algorithm's own answer (``algorithm.opt``): the ε-archive for OMOPSO-RL, the
non-dominated members of the current population for the pymoo MOEAs. After the search the
final front's policies are re-evaluated on held-out episodes (:mod:`omopso_rl.heldout`).

``env_id`` may also name one of pymoo's test problems (:mod:`omopso_rl.testproblems`): the
run's candidates are then decision vectors, its front is in the problem's minimised objectives,
and it has no held-out evaluation.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version

import numpy as np
from pymoo.core.problem import Problem

from .algorithms.registry import check_algorithm, check_settings, kind, make_algorithm, run_adapter
from .archive import non_dominated
from .envs import check_env_id
from .errors import UserError
from .evaluation import DEFAULT_ENGINE, EvaluationSettings, check_engine
from .heldout import evaluate_held_out
from .pairing import avoided_calls, evaluation_basis, initial_population, pairing_entry, start_from
from .policies import PolicySpec
from .problem import make_problem
from .resources import check_memory
from .runconfig import new_config
from .runfolder import HISTORY_COLUMNS, RunRecord, place_held_out
from .seeding import derive_seed, evaluation_seed
from .settings import RunDefinition
from .testproblems import TEST_PROBLEMS, TestProblem, is_test_problem


@dataclass(frozen=True)
class RunSpec(RunDefinition):
    """Everything that defines a run; the paper's settings are the defaults (each setting,
    its default and its range: :mod:`omopso_rl.settings`)."""

    def check(self) -> None:
        """Raise a one-line UserError for any setting of the wrong type or out of range, an
        unknown algorithm or an unknown engine."""
        check_algorithm(self.algorithm)
        super().check()
        check_engine(self.engine or DEFAULT_ENGINE)

    def check_settings(self) -> None:
        """Every check a run makes before its first evaluation, made now (one line each),
        and whether it fits in memory (:meth:`check_resources`)."""
        self.check()
        if is_test_problem(self.env_id):  # no environment, no network, no episodes
            if kind(self.algorithm) == "run":
                raise UserError(
                    f"{self.algorithm} trains on environments; a test problem needs a pymoo "
                    "Algorithm"
                )
            self.check_resources()
            n_obj = TEST_PROBLEMS[self.env_id][1]
            make_algorithm(self.algorithm, self.pop_size, n_obj, dict(self.algorithm_options))
            return
        check_env_id(self.env_id)
        EvaluationSettings.of(self, self.env_id, workers=self.workers)
        PolicySpec(1, "continuous", 1, self.hidden, self.activation)  # checks both
        self.check_resources()  # before building the algorithm, which may be large too
        check_settings(self.algorithm, self)  # a pymoo Algorithm is built; an adapter checks

    def check_resources(self) -> None:
        """Raise a one-line UserError if this run cannot fit in the available memory."""
        check_memory(self)


def run_warnings(counts: dict[str, int]) -> list[str]:
    """One line per thing a user must know about a run's results (stored in config.json)."""
    if counts["episodes"] and counts["diverged"] == counts["episodes"]:
        return [
            f"every one of the {counts['episodes']} episodes diverged (non-finite or unstable "
            "simulation): the front holds only the diverged return; check the bounds and network"
        ]
    return []


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide a run's results."""
    versions = {"python": platform.python_version()}
    for name in ("omopso-rl", "mujoco", "gymnasium", "mo-gymnasium", "pymoo", "numpy"):
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "unknown"
    return versions


def front_of(F: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The non-dominated rows of minimised objectives ``F`` and their ``X`` (pymoo order)."""
    keep = non_dominated(F)
    return F[keep], X[keep]


Progress = Callable[[dict], None]
# RunSpec settings that a run on a test problem does not use (left out of its config.json).
NOT_FOR_TEST_PROBLEMS = (
    "episodes",
    "max_episode_steps",
    "hidden",
    "activation",
    "bounds",
    "gamma",
    "engine",
    "workers",
    "policy",
)


def build_problem(spec: RunSpec) -> Problem:
    """The pymoo Problem of ``spec``: a test problem by name, or policy search on an env."""
    if is_test_problem(spec.env_id):
        return TestProblem(spec.env_id)
    return make_problem(
        spec.env_id,
        hidden=spec.hidden,
        episodes=spec.episodes,
        bounds=spec.bounds,
        seed=evaluation_seed(evaluation_basis(spec)),
        engine=spec.engine,
        workers=spec.workers,
        max_episode_steps=spec.max_episode_steps,
        activation=spec.activation,
        gamma=spec.gamma,
    )


def run(spec: RunSpec, progress: Progress | None = None) -> RunRecord:
    """Run ``spec`` and return its record (final front, policies, history).

    A pymoo Algorithm is stepped here generation by generation; an algorithm that trains on
    its own (registry kind ``"run"``) is handed the whole run by its adapter.
    """
    spec.check()
    if kind(spec.algorithm) == "run":
        return run_adapter(spec.algorithm)(spec, progress)
    problem = build_problem(spec)
    # Records hold maximised returns for environments, minimised objectives for test problems.
    minimise = isinstance(problem, TestProblem)
    sign = 1.0 if minimise else -1.0
    algorithm = make_algorithm(
        spec.algorithm, spec.pop_size, problem.n_obj, dict(spec.algorithm_options)
    )
    shared = spec.trial_seed is not None and start_from(
        algorithm, initial_population(spec.trial_seed, spec.pop_size, problem.xl, problem.xu)
    )
    algorithm.setup(
        problem,
        termination=("n_gen", spec.generations + 1),
        seed=derive_seed(spec.seed, "algorithm"),
        verbose=False,
    )
    history: dict[str, list[float]] = {name: [] for name in HISTORY_COLUMNS}
    history_fronts: dict[int, np.ndarray] = {}
    start = time.perf_counter()
    generation = 0
    F = X = np.empty((0, 0))
    while algorithm.has_next():
        algorithm.next()
        opt = algorithm.opt
        F, X = front_of(opt.get("F"), opt.get("X"))
        counts = problem.counts()
        row = {
            "generation": generation,
            **{k: counts[k] for k in ("evaluations", "episodes", "steps", "diverged")},
            "wall_time_s": time.perf_counter() - start,
            "front_size": len(F),
        }
        for name in HISTORY_COLUMNS:
            history[name].append(row[name])
        history_fronts[generation] = sign * F
        if progress is not None:
            progress(row)
        generation += 1
    config = new_config(
        spec,
        objective_names=problem.objective_names,
        n_var=problem.n_var,
        policy=None if minimise else problem.policy_spec.to_dict(),
        versions=package_versions(),
        warnings=run_warnings(problem.counts()),
        evaluation_calls=problem.n_calls,
    )
    if spec.trial_seed is not None:
        config["paired"] = pairing_entry(spec, shared, problem.n_calls)
        if minimise:  # a test problem has no episodes
            config["paired"] = {
                k: config["paired"][k] for k in ("trial_seed", "initial_population")
            }
    if minimise:  # no policies and no episodes: the settings of either do not apply
        for key in NOT_FOR_TEST_PROBLEMS:
            config.pop(key, None)
        config["objective_sense"] = "minimise"
    held_out = None
    if spec.held_out_episodes and not minimise:
        result = evaluate_held_out(
            problem.settings,
            X,
            run_seed=evaluation_basis(spec),
            training_calls=problem.n_calls,
            episodes=spec.held_out_episodes,
            avoid_calls=avoided_calls(spec, problem.n_calls),
        )
        config = place_held_out(config, result.info)
        held_out = result.returns
    return RunRecord(
        config=config,
        objective_names=problem.objective_names,
        front=sign * F,
        weights=X,
        policy=problem.policy_spec,
        history={k: np.asarray(v) for k, v in history.items()},
        history_fronts=history_fronts,
        held_out=held_out,
    )
