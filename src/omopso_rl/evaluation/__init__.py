"""Evaluating a population of policies: mean vector returns over seeded episodes.

Every engine follows the same contract (:mod:`omopso_rl.core.seeding` for the seeds):

- policy ``i`` of the call runs episodes ``j = 0 .. episodes-1``; episode ``j`` is reset with
  ``episode_reset_seed(seed, j)`` for every policy, and a discrete policy samples its actions
  with the uniform stream ``action_generator(seed, j)``;
- the return of an episode is the (optionally discounted) sum of its vector rewards, from
  reset until ``terminated`` or ``truncated`` (the time limit, or ``max_episode_steps``);
- an episode whose simulation diverges (a non-finite observation or reward, or a MuJoCo
  instability warning) ends there, and its return is ``DIVERGED_RETURN`` in every objective.

Engines: ``gym``, the reference (MO-Gymnasium's ``env.step``, one policy and one step at a
time), and ``fast``, the default (all episodes of a call in lockstep, batched forward passes,
MuJoCo stepped directly on ``workers`` threads); ``docs/engine.md`` describes and measures them.
"""

from __future__ import annotations

import numpy as np

from ..core.machine import usable_cores
from ..core.run_settings import DEFAULTS
from . import fast_engine, gym_engine
from .contract import (
    DEFAULT_ENGINE,
    DIVERGED_RETURN,
    ENGINES,
    Engine,
    Evaluation,
    EvaluationSettings,
    check_engine,
    diverged,
)

__all__ = [
    "DEFAULT_ENGINE",
    "DIVERGED_RETURN",
    "ENGINES",
    "Engine",
    "Evaluation",
    "EvaluationSettings",
    "check_engine",
    "diverged",
    "evaluate",
    "evaluate_policies",
]

ENGINES.update(gym=gym_engine.evaluate, fast=fast_engine.evaluate)


def evaluate(settings: EvaluationSettings, weights: np.ndarray, seed: int) -> Evaluation:
    """Evaluate the policies ``weights`` (n_policies, n_weights) with one engine call."""
    weights = np.atleast_2d(np.asarray(weights, dtype=np.float64))
    return ENGINES[settings.engine](settings, weights, int(seed))


def evaluate_policies(
    env_id: str,
    weights: np.ndarray,
    *,
    episodes: int = DEFAULTS.episodes,
    seed: int = 0,
    engine: str | None = None,
    workers: int | None = None,
    max_episode_steps: int | None = None,
    hidden: tuple[int, ...] = DEFAULTS.hidden,
    activation: str = DEFAULTS.activation,
    gamma: float = DEFAULTS.gamma,
) -> np.ndarray:
    """Mean vector returns, shape (n_policies, n_objectives), in reward units.

    ``workers``: evaluation threads, by default all usable cores (as the CLI); the returns do
    not depend on it.
    """
    settings = EvaluationSettings.on(
        env_id,
        workers=usable_cores() if workers is None else workers,
        episodes=episodes,
        hidden=hidden,
        activation=activation,
        max_episode_steps=max_episode_steps,
        gamma=gamma,
        engine=engine,
    )
    return evaluate(settings, weights, seed).mean_returns
