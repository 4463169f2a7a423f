"""Evaluating a population of policies: mean vector returns over seeded episodes.

Every engine follows the same contract (:mod:`omopso_rl.seeding` for the seeds):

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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..envs import check_env_id
from ..errors import UserError
from ..policies import PolicySpec
from ..resources import usable_cores
from ..settings import DEFAULTS, SETTINGS, RunSettings

# Return given, per objective, to an episode whose simulation diverged.
DIVERGED_RETURN = -1.0e6


def diverged(obs: np.ndarray, reward: np.ndarray, unstable: np.ndarray) -> np.ndarray:
    """Rows (episodes) that diverged at this step: unstable, or a non-finite observation
    or reward."""
    return unstable | ~np.isfinite(reward).all(axis=1) | ~np.isfinite(obs).all(axis=1)


@dataclass
class Evaluation:
    """What one engine call measured."""

    returns: np.ndarray  # (n_policies, episodes, n_objectives) per-episode returns
    steps: int  # environment steps taken, over all policies and episodes
    diverged: int = 0  # number of episodes that diverged

    @property
    def mean_returns(self) -> np.ndarray:
        """(n_policies, n_objectives): the fitness of each policy."""
        return self.returns.mean(axis=1)

    @property
    def episodes(self) -> int:
        return int(self.returns.shape[0] * self.returns.shape[1])


@dataclass(frozen=True)
class EvaluationSettings:
    """How policies are evaluated on one environment (shared by every call of a problem)."""

    env_id: str
    episodes: int = DEFAULTS.episodes
    hidden: tuple[int, ...] = DEFAULTS.hidden
    activation: str = DEFAULTS.activation
    max_episode_steps: int | None = DEFAULTS.max_episode_steps
    gamma: float = DEFAULTS.gamma
    engine: str = DEFAULTS.engine or "fast"
    workers: int = 1
    # The policy architecture; None: an MLP of ``hidden`` and ``activation`` with the paper's
    # head, built from the environment's spaces. Given, e.g. for policies trained elsewhere
    # (a run folder's ``PolicySpec``), it replaces ``hidden`` and ``activation``.
    policy: PolicySpec | None = None

    def __post_init__(self) -> None:
        for name in ("episodes", "max_episode_steps", "gamma", "workers"):
            SETTINGS[name].check(getattr(self, name))
        check_engine(self.engine)

    @classmethod
    def of(
        cls,
        run: RunSettings,
        env_id: str,
        *,
        workers: int = 1,
        policy: PolicySpec | None = None,
    ) -> EvaluationSettings:
        """The evaluation settings of a run with the settings ``run`` on ``env_id``."""
        return cls(
            env_id=env_id,
            episodes=run.episodes,
            hidden=tuple(int(h) for h in run.hidden),
            activation=run.activation,
            max_episode_steps=run.max_episode_steps,
            gamma=run.gamma,
            engine=run.engine or DEFAULT_ENGINE,
            workers=workers,
            policy=policy,
        )

    def policy_spec(self, observation_space, action_space) -> PolicySpec:
        """The architecture of the evaluated policies on an environment with these spaces."""
        built = PolicySpec.from_spaces(
            observation_space, action_space, self.hidden, self.activation
        )
        if self.policy is None:
            return built
        given = self.policy
        if (given.obs_dim, given.action_type, given.action_dim) != (
            built.obs_dim,
            built.action_type,
            built.action_dim,
        ):
            raise UserError(
                f"the policies take {given.obs_dim} observations and give {given.action_dim} "
                f"{given.action_type} actions; {self.env_id} has {built.obs_dim} and "
                f"{built.action_dim} {built.action_type}"
            )
        return given


Engine = Callable[[EvaluationSettings, np.ndarray, int], Evaluation]


def _gym_engine(settings: EvaluationSettings, weights: np.ndarray, seed: int) -> Evaluation:
    from .gym_engine import evaluate

    return evaluate(settings, weights, seed)


def _fast_engine(settings: EvaluationSettings, weights: np.ndarray, seed: int) -> Evaluation:
    from .fast_engine import evaluate

    return evaluate(settings, weights, seed)


# name -> engine; other engines register themselves here.
ENGINES: dict[str, Engine] = {"gym": _gym_engine, "fast": _fast_engine}
DEFAULT_ENGINE: str = DEFAULTS.engine or "fast"


def check_engine(name: str) -> None:
    """A one-line UserError unless ``name`` is a registered engine."""
    if name not in ENGINES:
        raise UserError(f"unknown engine {name!r}; choose one of {', '.join(ENGINES)}")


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
    check_env_id(env_id)
    run = RunSettings(
        episodes=episodes,
        hidden=tuple(hidden),
        activation=activation,
        max_episode_steps=max_episode_steps,
        gamma=gamma,
        engine=engine,
    )
    settings = EvaluationSettings.of(
        run, env_id, workers=usable_cores() if workers is None else workers
    )
    return evaluate(settings, weights, seed).mean_returns
