"""What every engine takes and returns: the settings of a call, its measurements, the rule
for diverging episodes, and the engines' registry (filled by :mod:`omopso_rl.evaluation`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..core.envs import check_alive_shift, check_env_id
from ..core.errors import UserError
from ..core.normalisation import check_filter
from ..core.policies import PolicySpec
from ..core.run_settings import DEFAULTS, SETTINGS, RunSettings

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
    # (n_policies, episodes): each episode's steps, and whether it diverged
    lengths: np.ndarray | None = None
    diverged_episodes: np.ndarray | None = None
    # With ``EvaluationSettings.records_states``: per episode, the number of states its policy
    # acted on, their entry-wise sum and sum of squares, each summed in step order (zeros for
    # an episode that diverged); shapes (n_policies, episodes) and (..., obs_dim).
    state_counts: np.ndarray | None = None
    state_sums: np.ndarray | None = None
    state_squares: np.ndarray | None = None

    @property
    def mean_returns(self) -> np.ndarray:
        """(n_policies, n_objectives): the fitness of each policy."""
        return self.returns.mean(axis=1)

    @property
    def episodes(self) -> int:
        return int(self.returns.shape[0] * self.returns.shape[1])


STATE_FIELDS = ("state_counts", "state_sums", "state_squares")


def states_of(recorded: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> dict:
    """:class:`Evaluation`'s state fields from (counts, sums, squares), or none."""
    if recorded is None:
        return {}
    counts, sums, squares = recorded
    return dict(zip(STATE_FIELDS, (counts, sums, squares), strict=True))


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
    # The policy set-up (docs/algorithm.md, "Policy set-ups"). An engine only records the
    # states (``records_states``); the problem keeps the running statistics, puts them in
    # front of each searched weight vector (``policy_spec`` then normalises), and shifts the
    # training returns. Held-out and later evaluations of saved policies shift nothing.
    observation_filter: str = DEFAULTS.observation_filter
    obs_std_floor: float = DEFAULTS.obs_std_floor
    alive_shift: float = DEFAULTS.alive_shift

    def __post_init__(self) -> None:
        for name in (
            "episodes",
            "max_episode_steps",
            "gamma",
            "workers",
            "obs_std_floor",
            "alive_shift",
        ):
            SETTINGS[name].check(getattr(self, name))
        check_engine(self.engine)
        check_filter(self.observation_filter)
        check_alive_shift(self.env_id, self.alive_shift)

    @property
    def normalises(self) -> bool:
        """Whether the policies of a run see normalised observations (its filter is on)."""
        return self.observation_filter != "none"

    @property
    def records_states(self) -> bool:
        """Whether an engine call records the states its policies acted on (the filter's
        statistics; a saved policy evaluated later needs none)."""
        return self.normalises and self.policy is None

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
            observation_filter=run.observation_filter,
            obs_std_floor=run.obs_std_floor,
            alive_shift=run.alive_shift,
        )

    @classmethod
    def on(cls, env_id: str, *, workers: int = 1, **run: Any) -> EvaluationSettings:
        """The evaluation settings on ``env_id`` (checked) of a run with the run settings
        ``run`` (keywords of :class:`~omopso_rl.core.run_settings.RunSettings`; the others default)."""
        check_env_id(env_id)
        return cls.of(RunSettings(**run), env_id, workers=workers)

    def policy_spec(self, observation_space, action_space) -> PolicySpec:
        """The architecture of the evaluated policies on an environment with these spaces
        (with the observation filter on, each weight vector starts with its normaliser)."""
        built = PolicySpec.from_spaces(
            observation_space, action_space, self.hidden, self.activation
        )
        if self.policy is None:
            return replace(built, obs_normalisation=True) if self.normalises else built
        self.policy.check_fits(built, self.env_id)
        return self.policy


Engine = Callable[[EvaluationSettings, np.ndarray, int], Evaluation]

# name -> engine; :mod:`omopso_rl.evaluation` registers ``gym`` and ``fast``, other engines
# register themselves here.
ENGINES: dict[str, Engine] = {}
DEFAULT_ENGINE: str = DEFAULTS.engine or "fast"


def check_engine(name: str) -> None:
    """A one-line UserError unless ``name`` is a registered engine."""
    if name not in ENGINES:
        raise UserError(f"unknown engine {name!r}; choose one of {', '.join(ENGINES)}")
