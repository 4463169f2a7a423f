"""The MORL problem: a pymoo Problem whose variables are policy weights.

Objectives inside pymoo are the *negated* mean vector returns (pymoo minimises); everything a
user sees elsewhere is in reward units, higher is better. Every evaluation goes through
:meth:`MORLProblem._evaluate`, the one place where evaluations, episodes and environment steps
are counted.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem

from ..core.envs import describe, objective_names
from ..core.policies import PolicySpec
from ..core.run_settings import DEFAULTS, check_bounds
from ..core.seeding import call_seed
from . import EvaluationSettings, evaluate

__all__ = ["MORLProblem", "check_bounds", "make_problem"]


class MORLProblem(Problem):
    """Policy search on one MO-Gymnasium environment (minimisation of negated returns)."""

    minimised = False  # a run records the returns, maximised: the negated objectives
    has_episodes = True  # a candidate is a policy, evaluated on episodes

    def __init__(
        self,
        settings: EvaluationSettings,
        bounds: tuple[float, float] = DEFAULTS.bounds,
        seed: int = 0,
    ) -> None:
        low, high = check_bounds(bounds)
        observation_space, action_space, n_objectives = describe(settings.env_id)
        self.settings = settings
        self.policy_spec = PolicySpec.from_spaces(
            observation_space, action_space, settings.hidden, settings.activation
        )
        self.objective_names = objective_names(settings.env_id, n_objectives)
        self.weight_bounds = (low, high)
        self.seed = int(seed)
        self.n_calls = 0
        self.n_evaluations = 0
        self.n_episodes = 0
        self.n_steps = 0
        self.n_diverged = 0
        n_var = self.policy_spec.n_weights
        super().__init__(n_var=n_var, n_obj=n_objectives, xl=low, xu=high)

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        X = np.atleast_2d(X)
        seed = call_seed(self.seed, self.n_calls)
        self.n_calls += 1
        result = evaluate(self.settings, X, seed)
        self.n_evaluations += len(X)
        self.n_episodes += result.episodes
        self.n_steps += result.steps
        self.n_diverged += result.diverged
        out["F"] = -result.mean_returns

    def counts(self) -> dict[str, int]:
        """Evaluations, episodes, environment steps and diverged episodes so far."""
        return {
            "evaluations": self.n_evaluations,
            "episodes": self.n_episodes,
            "steps": self.n_steps,
            "diverged": self.n_diverged,
        }


def make_problem(
    env_id: str,
    hidden: tuple[int, ...] = DEFAULTS.hidden,
    episodes: int = DEFAULTS.episodes,
    bounds: tuple[float, float] = DEFAULTS.bounds,
    *,
    seed: int = 0,
    engine: str | None = None,
    workers: int = 1,
    max_episode_steps: int | None = None,
    activation: str = DEFAULTS.activation,
    gamma: float = DEFAULTS.gamma,
) -> MORLProblem:
    """A pymoo Problem for any registered MO-Gymnasium id (``n_var`` = number of weights)."""
    settings = EvaluationSettings.on(
        env_id,
        workers=workers,
        episodes=episodes,
        hidden=hidden,
        activation=activation,
        max_episode_steps=max_episode_steps,
        gamma=gamma,
        engine=engine,
    )
    return MORLProblem(settings, bounds=bounds, seed=seed)
