"""Held-out evaluation: a run's final set re-evaluated on episodes that no training call used.

Training returns are means over a few seeded episodes, and an elitist archive keeps the policies
that were lucky on them. After its search a run therefore evaluates every policy of its final
set (the rows of ``front.csv``, in the same order) once more, through the same engine and
settings (environment, episode cap, discount, network), on ``episodes`` held-out episodes, and
stores their mean returns in ``held_out.csv`` (docs/run-folder.md). These evaluations are not
part of the search budget: they are counted in config.json's ``held_out`` entry, never in
``history.csv``.

The same episodes give the γ-discounted returns too (γ = :data:`DISCOUNT`, 0.99 as the
morl-baselines protocol takes them; ``held_out.discount`` in config.json), evaluated by a second
call with the held-out seed and ``gamma = γ``, in ``held_out_discounted.csv``: a report takes
either without evaluating again. A run whose own discount is γ needs no second call.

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

from ..core.envs import check_env_id, describe
from ..core.errors import UserError
from ..core.run_settings import DEFAULTS
from ..core.seeding import call_seed, derive_seed, episode_reset_seed, evaluation_seed
from ..evaluation import EvaluationSettings, evaluate
from .config import RunConfig
from .folder import RunRecord, load_run, update_held_out

DEFAULT_EPISODES = DEFAULTS.held_out_episodes
SEED_KEY = "held-out"
DISCOUNT = 0.99  # γ of the discounted held-out returns (the morl-baselines protocol's)


def check_discount(gamma: float) -> float:
    """``gamma`` as a float; a one-line UserError unless it lies in (0, 1]."""
    value = float(gamma)
    if not 0.0 < value <= 1.0:
        raise UserError(f"the discount factor gamma must lie in (0, 1], got {gamma!r}")
    return value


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
    info: dict  # episodes, seed, candidate, training_calls, training_episodes, steps, diverged,
    # discount
    discounted: np.ndarray | None = None  # (k, m) the same episodes' γ-discounted mean returns


def discounted_returns(
    settings: EvaluationSettings, weights: np.ndarray, seed: int, episodes: int, gamma: float
) -> np.ndarray:
    """The γ-discounted mean returns of ``weights`` on the held-out episodes of ``seed``."""
    return evaluate(replace(settings, episodes=episodes, gamma=gamma), weights, seed).mean_returns


def evaluate_held_out(
    settings: EvaluationSettings,
    weights: np.ndarray,
    *,
    run_seed: int,
    training_calls: int,
    episodes: int = DEFAULT_EPISODES,
    avoid_calls: int | None = None,
    discount: float = DISCOUNT,
) -> HeldOut:
    """Evaluate ``weights`` on ``episodes`` held-out episodes with the run's ``settings``.

    ``settings.episodes`` is the run's number of training episodes per evaluation; its
    ``training_calls`` first calls are the ones whose episodes are avoided, or the first
    ``avoid_calls`` where given (a paired study's bound; recorded as ``avoided_calls``).
    ``discount``: the γ of the discounted returns recorded beside them.
    """
    discount = check_discount(discount)
    if episodes < 1:
        raise UserError(f"held-out episodes must be at least 1, got {episodes}")
    avoided = training_calls if avoid_calls is None else max(training_calls, avoid_calls)
    used = training_reset_seeds(run_seed, avoided, settings.episodes)
    seed, candidate = choose_seed(run_seed, episodes, used)
    result = evaluate(replace(settings, episodes=episodes), weights, seed)
    info: dict = {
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
    info["discount"] = discount
    discounted = (
        result.mean_returns
        if discount == settings.gamma
        else discounted_returns(settings, weights, seed, episodes, discount)
    )
    return HeldOut(returns=result.mean_returns, info=info, discounted=discounted)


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


def check_objectives(record: RunRecord) -> None:
    """Raise a one-line UserError unless the run's objectives are its environment's: a run
    folder claiming another number of objectives cannot be replayed there."""
    check_env_id(record.env_id)
    n_obj = describe(record.env_id)[2]
    if len(record.objective_names) != n_obj:
        raise UserError(
            f"{record.path}: its front has {len(record.objective_names)} objectives "
            f"({', '.join(record.objective_names)}) where {record.env_id} has {n_obj}; "
            "it is no run of this environment"
        )


def add_held_out(
    path: str | Path,
    episodes: int = DEFAULT_EPISODES,
    workers: int = 1,
    force: bool = False,
    record: RunRecord | None = None,
    discount: float = DISCOUNT,
) -> bool:
    """Add held-out returns to the run folder ``path``; False where it already holds them (or
    where held-out evaluation does not apply: a deterministic test problem).

    The folder gets exactly the ``held_out.csv``, ``held_out_discounted.csv`` and config.json
    entry that the run would have written itself with ``held_out_episodes = episodes``.
    Held-out returns over another number of episodes are replaced only with ``force``. A folder
    whose held-out returns predate the discounted ones (or hold them at another γ) gets the
    discounted returns of the same episodes (its recorded seed): its ``held_out.csv`` stays.
    """
    discount = check_discount(discount)
    path = Path(path)
    record = load_run(path) if record is None else record
    if record.policy is None:  # a deterministic test problem: nothing to hold out
        return False
    check_objectives(record)
    current = record.config.get("held_out")
    if record.held_out is not None and current is not None:
        if int(current.get("episodes", -1)) == episodes:
            if current.get("discount") == discount and record.held_out_discounted is not None:
                return False
            if "discount" in current and not force:
                raise UserError(
                    f"{path} holds held-out returns discounted with gamma {current['discount']}, "
                    f"not {discount}; pass --force to replace them"
                )
            return _add_discounted(path, record, current, discount, workers)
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
        discount=discount,
    )
    _check_unchanged(path, current)
    update_held_out(path, record, held_out.returns, held_out.info, held_out.discounted)
    return True


def _check_unchanged(path: Path, current: dict | None) -> None:
    """What --force was checked against must still hold now that the returns are known."""
    if load_run(path).config.get("held_out") != current:
        raise UserError(
            f"{path}: its held-out returns were changed while these were evaluated; nothing "
            "was written, run the command again"
        )


def _add_discounted(path: Path, record: RunRecord, current: dict, gamma: float, workers) -> bool:
    """Give a run folder's held-out episodes (its recorded seed) their γ-discounted returns."""
    try:
        settings = settings_of(record.config, workers)
    except UserError as error:
        raise UserError(f"{path}: {error}") from None
    returns = np.asarray(record.held_out, dtype=float)
    episodes, seed = int(current["episodes"]), int(current["seed"])
    discounted = (
        returns
        if gamma == settings.gamma
        else discounted_returns(settings, record.weights, seed, episodes, gamma)
    )
    _check_unchanged(path, current)
    update_held_out(path, record, returns, {**current, "discount": gamma}, discounted)
    return True
