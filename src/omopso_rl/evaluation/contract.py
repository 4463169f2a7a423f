"""What every engine takes and returns: the settings of a call, its measurements, the rule
for diverging episodes, and the engines' registry (filled by :mod:`omopso_rl.evaluation`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ..policies import PolicySpec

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
    episodes: int = 5
    hidden: tuple[int, ...] = (4, 4, 4)
    activation: str = "tanh"
    max_episode_steps: int | None = None
    gamma: float = 1.0
    engine: str = "fast"
    workers: int = 1
    # The policy architecture; None: an MLP of ``hidden`` and ``activation`` with the paper's
    # head, built from the environment's spaces. Given, e.g. for policies trained elsewhere
    # (a run folder's ``PolicySpec``), it replaces ``hidden`` and ``activation``.
    policy: PolicySpec | None = None

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise UserError(f"episodes must be at least 1, got {self.episodes}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise UserError(f"max_episode_steps must be at least 1, got {self.max_episode_steps}")
        if not 0.0 <= self.gamma <= 1.0:
            raise UserError(f"the discount factor gamma must lie in [0, 1], got {self.gamma}")
        if self.workers < 1:
            raise UserError(f"workers must be at least 1, got {self.workers}")
        if self.engine not in ENGINES:
            raise UserError(f"unknown engine {self.engine!r}; choose one of {', '.join(ENGINES)}")

    def policy_spec(self, observation_space, action_space) -> PolicySpec:
        """The architecture of the evaluated policies on an environment with these spaces."""
        built = PolicySpec.from_spaces(
            observation_space, action_space, self.hidden, self.activation
        )
        if self.policy is None:
            return built
        self.policy.check_fits(built, self.env_id)
        return self.policy


Engine = Callable[[EvaluationSettings, np.ndarray, int], Evaluation]

# name -> engine; :mod:`omopso_rl.evaluation` registers ``gym`` and ``fast``, other engines
# register themselves here.
ENGINES: dict[str, Engine] = {}
DEFAULT_ENGINE = "fast"
