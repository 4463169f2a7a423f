"""One run: an algorithm on a MORL problem, recorded generation by generation.

This module computes and returns a :class:`~omopso_rl.run.folder.RunRecord`; writing it is
left to the caller (``runfolder.write_run``), so that a study's workers (local or on a Ray
cluster) send results back to the one process that writes them.

The front of a run, at every generation and for every algorithm alike, is the non-dominated
subset of the algorithm's own answer (``algorithm.opt``): the ε-archive for OMOPSO-RL, the
non-dominated members of the current population for the pymoo MOEAs. After the search the
final front's policies are re-evaluated on held-out episodes (:mod:`omopso_rl.run.held_out`).

Every algorithm's search ends in a :class:`~omopso_rl.algorithms.adapter.SearchResult`: the
population loop here (:func:`search`) and a foreign adapter's ``train`` (an algorithm that
trains on its own, e.g. PGMORL) alike, each given the same :class:`RunContext`
(:func:`context_of`); :func:`record` turns any of them into the run's record.

``env_id`` may also name one of pymoo's test problems (:mod:`omopso_rl.core.testproblems`): the
run's candidates are then decision vectors, its front is in the problem's minimised objectives,
and it has no held-out evaluation.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..algorithms.adapter import Progress, RunContext, SearchResult
from ..algorithms.registry import (
    ALGORITHMS,
    Entry,
    check_algorithm,
    check_settings,
    exception_line,
    lookup,
    make_algorithm,
)
from ..analysis.plots import plot_front
from ..core.dominance import non_dominated_mask
from ..core.envs import check_env_id
from ..core.errors import UserError
from ..core.memory import check_memory
from ..core.policies import PolicySpec
from ..core.run_settings import DEFAULTS, ENVIRONMENT_SETTINGS, RunDefinition
from ..core.seeding import derive_seed, evaluation_seed
from ..core.testproblems import TEST_PROBLEMS, TestProblem, is_test_problem
from ..core.versions import installed_versions, source_commit
from ..evaluation import DEFAULT_ENGINE, EvaluationSettings, check_engine
from ..evaluation.problem import MORLProblem
from .config import new_config
from .diagnostics import DIAGNOSTICS, generation_diagnostics
from .folder import RunRecord, place_held_out
from .folder_files import HISTORY_COLUMNS
from .held_out import evaluate_held_out
from .paired_trials import (
    avoided_calls,
    evaluation_basis,
    initial_population,
    pairing_entry,
    start_from,
)


@dataclass(frozen=True)
class RunSpec(RunDefinition):
    """Everything that defines a run; the paper's settings are the defaults (each setting,
    its default and its range: :mod:`omopso_rl.core.run_settings`)."""

    def check(self) -> None:
        """Raise a one-line UserError for any setting of the wrong type or out of range, an
        unknown algorithm or an unknown engine."""
        check_algorithm(self.algorithm)
        super().check()
        check_engine(self.engine or DEFAULT_ENGINE)
        if lookup(self.algorithm).trains_on_its_own and (
            self.observation_filter != DEFAULTS.observation_filter
            or self.alive_shift != DEFAULTS.alive_shift
        ):
            raise UserError(
                f"{self.algorithm} trains its own networks on its own normalised observations "
                "and the environment's rewards: observation_filter and alive_shift do not "
                "apply to it"
            )

    def check_settings(self) -> None:
        """Every check a run makes before its first evaluation, made now (one line each),
        and whether it fits in memory (:meth:`check_resources`)."""
        self.check()
        # Checked by name: no problem is built before the run (building one makes its
        # environment); a test problem has no environment, no network, no episodes.
        if is_test_problem(self.env_id):
            if lookup(self.algorithm).trains_on_its_own:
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
    names = ("omopso-rl", "mujoco", "gymnasium", "mo-gymnasium", "pymoo", "numpy")
    return {"python": platform.python_version(), **installed_versions(names)}


def front_of(F: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The non-dominated rows of minimised objectives ``F`` and their ``X`` (pymoo order)."""
    keep = non_dominated_mask(F)
    return F[keep], X[keep]


# RunSpec settings that a run on a test problem does not use (left out of its config.json).
NOT_FOR_TEST_PROBLEMS = (*ENVIRONMENT_SETTINGS, "workers", "policy")


def build_problem(spec: RunSpec, context: RunContext) -> TestProblem | MORLProblem:
    """The pymoo Problem of ``spec``: a test problem by name, or policy search on an env with
    the context's evaluation settings and seed."""
    if context.evaluation is None:
        return TestProblem(spec.env_id)
    return MORLProblem(context.evaluation, bounds=spec.bounds, seed=context.evaluation_seed)


def context_of(spec: RunSpec, progress: Progress | None = None) -> RunContext:
    """What the run layer decides for the search of ``spec``: the engine's settings, the seed
    of its evaluation calls (the trial seed's in a paired study) and the trial's population."""
    evaluation = None
    # The one place a run decides its kind: the problem is made from what this returns
    # (build_problem), and everything after asks the problem or the result.
    if not is_test_problem(spec.env_id):
        evaluation = EvaluationSettings.of(spec, spec.env_id, workers=spec.workers)
    shared = None
    if spec.trial_seed is not None:
        shared = partial(initial_population, spec.trial_seed, spec.pop_size)
    return RunContext(
        evaluation=evaluation,
        evaluation_seed=evaluation_seed(evaluation_basis(spec)),
        initial_population=shared,
        progress=progress,
    )


def run(spec: RunSpec, progress: Progress | None = None) -> RunRecord:
    """Run ``spec`` and return its record (final front, policies, history, held-out returns).

    A pymoo Algorithm is stepped here generation by generation (:func:`search`); an algorithm
    that trains on its own is handed the whole search by its adapter. :func:`record` makes
    the record of either.
    """
    spec.check()
    entry = lookup(spec.algorithm)
    context = context_of(spec, progress)
    if entry.trains_on_its_own:
        result = entry.load_adapter().train(spec, context)
    else:
        result = search(spec, entry, context)
    return record(spec, result)


def search(spec: RunSpec, entry: Entry, context: RunContext) -> SearchResult:
    """The pymoo Algorithm of ``entry`` stepped by ``next()`` on the problem of ``spec``."""
    problem = build_problem(spec, context)
    # Records hold maximised returns for environments, minimised objectives for test problems.
    sign = 1.0 if problem.minimised else -1.0
    algorithm = entry.build(spec.pop_size, problem.n_obj, dict(spec.algorithm_options))
    shared = context.initial_population is not None and start_from(
        algorithm, context.initial_population(problem.xl, problem.xu)
    )
    # a researcher's algorithm (outside the table) that fails is one line naming it and what
    # failed; a failure of the package's own algorithms is a bug, and keeps its traceback
    own = entry.name in ALGORITHMS
    with _failing(entry, own, "its setup"):
        algorithm.setup(
            problem,
            termination=("n_gen", spec.generations + 1),
            seed=derive_seed(spec.seed, "algorithm"),
            verbose=False,
        )
    history: dict[str, list[float]] = {name: [] for name in HISTORY_COLUMNS}
    diagnostics: dict[str, list[float]] = {name: [] for name in DIAGNOSTICS}
    before = problem.counts()
    history_fronts: dict[int, np.ndarray] = {}
    start = time.perf_counter()
    generation = 0
    F = X = trained = np.empty((0, 0))
    # With a policy set-up (docs/algorithm.md) the front is in the environment's own units
    # (no alive-bonus shift) and each policy keeps the filter's statistics it was evaluated
    # under; with the paper's (and on a test problem), both are the algorithm's own F and X.
    while True:
        with _failing(entry, own, f"generation {generation}"):
            if not algorithm.has_next():
                break
            algorithm.next()
        trained, X = _result_of(entry, algorithm.opt, generation, problem.n_obj)
        problem.end_generation()
        F = problem.returns_of(trained, X)
        keep = non_dominated_mask(F)
        F, X, trained = F[keep], X[keep], trained[keep]
        counts = problem.counts()
        row = {
            "generation": generation,
            **{k: counts[k] for k in ("evaluations", "episodes", "steps", "diverged")},
            "wall_time_s": time.perf_counter() - start,
            "front_size": len(F),
        }
        for name in HISTORY_COLUMNS:
            history[name].append(row[name])
        for name, value in generation_diagnostics(algorithm, counts, before).items():
            diagnostics[name].append(value)
        before = counts
        history_fronts[generation] = sign * F
        if context.progress is not None:
            context.progress(row)
        generation += 1
    X = problem.policies_of(trained, X)
    return SearchResult(
        objective_names=problem.objective_names,
        front=sign * F,
        weights=X,
        policy=problem.policy_spec,
        history={k: np.asarray(v) for k, v in history.items()},
        history_fronts=history_fronts,
        diagnostics=diagnostics,
        evaluation=problem.saved_settings(),
        evaluation_calls=problem.n_calls,
        shared_population=shared,
        warnings=run_warnings(problem.counts()),
    )


@contextmanager
def _failing(entry: Entry, own: bool, stage: str) -> Iterator[None]:
    """An exception of a researcher's algorithm during ``stage`` as a one-line UserError."""
    try:
        yield
    except (UserError, MemoryError):
        raise
    except Exception as error:
        if own:
            raise
        raise UserError(
            f"algorithm {entry.name!r} failed in {stage}: {exception_line(error)}"
        ) from None


def _result_of(entry: Entry, opt, generation: int, n_obj: int) -> tuple[np.ndarray, np.ndarray]:
    """``F`` and ``X`` of ``algorithm.opt`` after ``generation``; a one-line UserError where it
    holds no solution, or solutions of the wrong shape (a researcher's algorithm)."""
    F = None if opt is None else opt.get("F")
    X = None if opt is None else opt.get("X")
    try:
        F = np.asarray(F, dtype=np.float64)
        X = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError):
        F = X = np.empty(0)
    if F.ndim != 2 or X.ndim != 2 or not len(F) or F.shape[1] != n_obj:
        raise UserError(
            f"algorithm {entry.name!r} gave an empty result in generation {generation} (its "
            f"opt holds no solution with {n_obj} objectives): nothing to write"
        )
    return F, X


def record(spec: RunSpec, result: SearchResult) -> RunRecord:
    """The record of ``spec`` from its search's ``result`` (any algorithm's): config.json
    and, on an environment, the held-out evaluation of the final policies."""
    config = {
        # the job's settings (the engine it used), as for every job of a study; policies
        # trained elsewhere have their own architecture, in "policy"
        **new_config(spec),
        "objective_names": result.objective_names,
        "n_var": result.n_var,
        "policy": None if result.policy is None else result.policy.to_dict(),
        **result.entries,
        "versions": {**package_versions(), **result.versions},
        # the source's git commit, where the package runs from a checkout (never in a result
        # file: config.json alone)
        **({} if source_commit() is None else {"source": source_commit()}),
        **({} if result.warnings is None else {"warnings": result.warnings}),
        "evaluation_calls": result.evaluation_calls,
    }
    if spec.trial_seed is not None:
        config["paired"] = pairing_entry(spec, result.shared_population, result.evaluation_calls)
        if not result.has_episodes:  # a test problem's: no evaluation calls to avoid
            config["paired"] = {
                k: config["paired"][k] for k in ("trial_seed", "initial_population")
            }
    if not result.has_episodes:  # no policies, no episodes: the settings of either do not apply
        for key in NOT_FOR_TEST_PROBLEMS:
            config.pop(key, None)
        config["objective_sense"] = "minimise"
    held_out = discounted = None
    if spec.held_out_episodes and result.evaluation is not None:
        evaluated = evaluate_held_out(
            result.evaluation,
            result.weights,
            run_seed=evaluation_basis(spec),
            training_calls=result.evaluation_calls,
            episodes=spec.held_out_episodes,
            avoid_calls=avoided_calls(spec, result.evaluation_calls),
        )
        config = place_held_out(config, evaluated.info)
        held_out, discounted = evaluated.returns, evaluated.discounted
    return RunRecord(
        config=config,
        objective_names=result.objective_names,
        front=result.front,
        weights=result.weights,
        policy=result.policy,
        history=result.history,
        history_fronts=result.history_fronts,
        held_out=held_out,
        held_out_discounted=discounted,
        diagnostics=result.diagnostics,
    )


def draw_front(record: RunRecord, folder: Path) -> None:
    """The run's final front as ``front.png`` in ``folder`` (a figure of
    :func:`~omopso_rl.run.folder.write_run`)."""
    title = f"{record.config['algorithm']} on {record.config['env_id']}"
    plot_front(record.front, list(record.objective_names), folder / "front.png", title=title)
