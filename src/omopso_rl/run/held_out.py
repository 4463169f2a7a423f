"""Held-out evaluation: a run's final set re-evaluated on episodes that no training call used.

Training returns are means over a few seeded episodes, and an elitist archive keeps the policies
that were lucky on them. After its search a run therefore evaluates every policy of its final
set (the rows of ``front.csv``, in the same order) once more, through the same engine and
settings (environment, episode cap, discount, network), on ``episodes`` held-out episodes, and
stores their mean returns in ``held_out.csv`` (docs/run-folder.md). These evaluations are not
part of the search budget: they are counted in config.json's ``held_out`` entry, never in
``history.csv``.

Seeds: training call ``k`` of a run with seed ``s`` resets its episode ``j`` with
``episode_reset_seed(call_seed(evaluation_seed(s), k), j)`` (:mod:`omopso_rl.core.seeding`). The
held-out call's seed is the first candidate ``derive_seed(s, "held-out", i)``, ``i = 0, 1, ...``,
none of whose episode reset seeds is a reset seed of any training call of the run: the held-out
episodes are disjoint from the training episodes by construction, not by chance. In a paired
study (:mod:`omopso_rl.run.paired_trials`) ``s`` is the trial seed, and the calls avoided are the first
``avoided_calls`` of config.json's ``paired`` entry, a bound on the calls of every algorithm of
the trial: the held-out episodes are the same for all of them and disjoint from all their
training episodes.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.run_settings import DEFAULTS
from ..core.seeding import call_seed, derive_seed, episode_reset_seed, evaluation_seed
from ..evaluation import EvaluationSettings, evaluate
from .config import RunConfig
from .folder import RunRecord, load_run, update_held_out

DEFAULT_EPISODES = DEFAULTS.held_out_episodes
SEED_KEY = "held-out"


def training_reset_seeds(run_seed: int, calls: int, episodes: int) -> set[int]:
    """Every episode reset seed of the first ``calls`` training calls of a run."""
    problem_seed = evaluation_seed(run_seed)
    return {
        episode_reset_seed(call_seed(problem_seed, k), j)
        for k in range(calls)
        for j in range(episodes)
    }


def reset_seeds(seed: int, episodes: int) -> list[int]:
    """The episode reset seeds of one evaluation call with seed ``seed``."""
    return [episode_reset_seed(seed, j) for j in range(episodes)]


def choose_seed(run_seed: int, episodes: int, used: set[int]) -> tuple[int, int]:
    """``(seed, candidate)``: the first held-out candidate none of whose reset seeds is ``used``."""
    for candidate in itertools.count():
        seed = derive_seed(run_seed, SEED_KEY, candidate)
        if used.isdisjoint(reset_seeds(seed, episodes)):
            return seed, candidate
    raise AssertionError("unreachable")  # pragma: no cover


@dataclass(frozen=True)
class HeldOut:
    """The held-out returns of a final set and the config.json entry that describes them."""

    returns: np.ndarray  # (k, m) mean returns in reward units, rows as in front.csv
    info: dict  # episodes, seed, candidate, training_calls, training_episodes, steps, diverged


def evaluate_held_out(
    settings: EvaluationSettings,
    weights: np.ndarray,
    *,
    run_seed: int,
    training_calls: int,
    episodes: int = DEFAULT_EPISODES,
    avoid_calls: int | None = None,
) -> HeldOut:
    """Evaluate ``weights`` on ``episodes`` held-out episodes with the run's ``settings``.

    ``settings.episodes`` is the run's number of training episodes per evaluation; its
    ``training_calls`` first calls are the ones whose episodes are avoided, or the first
    ``avoid_calls`` where given (a paired study's bound; recorded as ``avoided_calls``).
    """
    if episodes < 1:
        raise UserError(f"held-out episodes must be at least 1, got {episodes}")
    avoided = training_calls if avoid_calls is None else max(training_calls, avoid_calls)
    used = training_reset_seeds(run_seed, avoided, settings.episodes)
    seed, candidate = choose_seed(run_seed, episodes, used)
    result = evaluate(replace(settings, episodes=episodes), weights, seed)
    info = {
        "episodes": int(episodes),
        "seed": int(seed),
        "candidate": int(candidate),
        "training_calls": int(training_calls),
        "training_episodes": int(settings.episodes),
        "steps": int(result.steps),
        "diverged": int(result.diverged),
    }
    if avoid_calls is not None:
        info["avoided_calls"] = int(avoided)
    return HeldOut(returns=result.mean_returns, info=info)


def settings_of(config: dict, workers: int = 1) -> EvaluationSettings:
    """The training evaluation settings of a run, from its config.json."""
    try:
        return RunConfig.of(config).evaluation_settings(workers=workers)
    except ValueError as error:
        raise UserError(f"config.json lacks a run setting: {error}") from None


def training_calls_of(record: RunRecord) -> int:
    """The number of training evaluation calls of a run.

    Runs record it in config.json (``evaluation_calls``). For a run folder written before that,
    its final number of evaluations is used: every call evaluates at least one policy, so this
    bounds the calls from above and the seeds avoided are a superset of the training seeds.
    """
    calls = record.config.get("evaluation_calls")
    if calls is not None:
        return int(calls)
    evaluations = record.history.get("evaluations")
    return int(evaluations[-1]) if evaluations is not None and len(evaluations) else 0


def add_held_out(
    path: str | Path, episodes: int = DEFAULT_EPISODES, workers: int = 1, force: bool = False
) -> bool:
    """Add held-out returns to the run folder ``path``; False where it already holds them (or
    where held-out evaluation does not apply: a deterministic test problem).

    The folder gets exactly the ``held_out.csv`` and config.json entry that the run would have
    written itself with ``held_out_episodes = episodes``. Held-out returns over another number
    of episodes are replaced only with ``force``.
    """
    path = Path(path)
    record = load_run(path)
    if record.policy is None:  # a deterministic test problem: nothing to hold out
        return False
    current = record.config.get("held_out")
    if record.held_out is not None and current is not None:
        if int(current.get("episodes", -1)) == episodes:
            return False
        if not force:
            raise UserError(
                f"{path} holds held-out returns over {current.get('episodes')} episodes, "
                f"not {episodes}; pass --force to replace them"
            )
    try:
        settings = settings_of(record.config, workers)
    except UserError as error:
        raise UserError(f"{path}: {error}") from None
    paired = record.config.get("paired")
    held_out = evaluate_held_out(
        settings,
        record.weights,
        run_seed=int(record.config["seed"] if paired is None else paired["trial_seed"]),
        training_calls=training_calls_of(record),
        episodes=episodes,
        avoid_calls=None if paired is None else int(paired["avoided_calls"]),
    )
    update_held_out(path, record, held_out.returns, held_out.info)
    return True
