"""What every algorithm's run hands back to the run layer, and what a foreign adapter is given.

A run is an algorithm's search followed by the run layer's record of it (config.json, the
held-out evaluation, the run folder). The search ends in a :class:`SearchResult`: the final
policies and their returns, the history of the search, and the settings the policies were
evaluated under. The run layer's population loop (a pymoo Algorithm stepped by ``next()``)
returns one, and so does a *foreign adapter*, an algorithm that trains on its own (PGMORL,
:mod:`omopso_rl.algorithms.pgmorl`): a module with

- ``check(spec)``: a one-line UserError for anything it cannot run, before a study starts;
- ``train(spec, context) -> SearchResult``: the whole search.

``spec`` is the run's settings (a ``RunSpec``); :class:`RunContext` holds what the run layer
decides for it (the engine's settings, the seeds of its evaluation calls, a paired trial's
first population, the progress callback). Nothing here imports the run layer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..core.policies import PolicySpec
from ..evaluation import EvaluationSettings

Progress = Callable[[dict], None]


@dataclass(frozen=True)
class RunContext:
    """What the run layer hands an algorithm's search."""

    # Our engine's settings for the run (environment, episodes, episode limit, discount,
    # engine, workers, the run's network); an adapter with policies of its own evaluates
    # with ``replace(evaluation, policy=its PolicySpec)``. None on a test problem.
    evaluation: EvaluationSettings | None
    # The seed of the run's evaluation calls: call k resets its episodes from
    # ``call_seed(evaluation_seed, k)`` (omopso_rl.core.seeding), as a problem's calls do.
    evaluation_seed: int
    # A paired trial's shared first population, drawn in the given bounds ``(xl, xu)``
    # (omopso_rl.run.paired_trials); None when the run is not paired.
    initial_population: Callable[[Any, Any], np.ndarray] | None = None
    progress: Progress | None = None  # called with a history row (and more keys) as it goes


@dataclass(frozen=True)
class SearchResult:
    """An algorithm's raw result: its final policies, their returns and its history."""

    objective_names: list[str]
    front: np.ndarray  # (k, m): mean returns (maximised); a test problem's minimised objectives
    weights: np.ndarray  # (k, n_var): the flat policy vectors (decision vectors), rows of front
    policy: PolicySpec | None  # the policies' architecture; None: a test problem's vectors
    history: dict[str, np.ndarray]  # the columns of history.csv (one row per generation)
    history_fronts: dict[int, np.ndarray]  # generation -> its front, as ``front``
    evaluation: EvaluationSettings | None  # the settings ``front`` was evaluated under
    evaluation_calls: int  # our evaluation calls (the held-out episodes avoid theirs)
    shared_population: bool = False  # whether it started from a paired trial's population
    # The algorithm's own config.json entries, placed after "policy" (PGMORL: "pgmorl").
    entries: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)  # the packages it adds
    # What a user must know about the results (config.json's "warnings"); None: the
    # algorithm has no such check and its config.json has no "warnings" entry.
    warnings: list[str] | None = None
    # The columns of diagnostics.csv (omopso_rl.run.diagnostics); None: not recorded.
    diagnostics: dict[str, list[float]] | None = None

    @property
    def n_var(self) -> int:
        return int(self.weights.shape[1])

    @property
    def has_episodes(self) -> bool:
        """Whether ``front`` holds returns of policies on episodes; else a test problem's
        minimised objectives of decision vectors (no policies, no episodes)."""
        return self.policy is not None


class Adapter(Protocol):
    """A foreign algorithm's module (registered in ``algorithms/registry.py``)."""

    def check(self, spec: Any) -> None: ...

    def train(self, spec: Any, context: RunContext) -> SearchResult: ...
