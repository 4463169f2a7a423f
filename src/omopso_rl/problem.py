"""The MORL problem: a pymoo Problem whose variables are policy weights.

Objectives inside pymoo are the *negated* mean vector returns (pymoo minimises); everything a
user sees elsewhere is in reward units, higher is better. Every evaluation goes through
:meth:`MORLProblem._evaluate`, the one place where evaluations, episodes and environment steps
are counted.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem

from .envs import check_env_id, describe, objective_names
from .errors import UserError
from .evaluation import DEFAULT_ENGINE, EvaluationSettings, evaluate
from .policies import PolicySpec
from .seeding import call_seed

# The largest magnitude of a weight bound: sums and differences of weights (velocities,
# mutation steps) stay finite far beyond it.
MAX_BOUND = 1e100


def check_bounds(bounds) -> tuple[float, float]:
    """``bounds`` as two finite floats ``low < high`` within ``±MAX_BOUND``, or a one-line
    UserError."""
    try:
        low, high = bounds
    except (TypeError, ValueError):
        raise UserError(f"bounds must be a pair [low, high], got {bounds!r}") from None
    for value in (low, high):
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
            raise UserError(f"bounds must be two numbers, got {bounds!r}")
    if not (np.isfinite(low) and np.isfinite(high)):
        raise UserError(f"bounds must be finite, got {list(bounds)!r}")
    if not low < high:
        raise UserError(f"bounds must satisfy low < high, got {list(bounds)!r}")
    if max(abs(low), abs(high)) > MAX_BOUND:
        raise UserError(
            f"bounds must lie within ±{MAX_BOUND:g} (the search's differences of weights "
            f"overflow beyond), got {list(bounds)!r}"
        )
    return float(low), float(high)


class MORLProblem(Problem):
    """Policy search on one MO-Gymnasium environment (minimisation of negated returns)."""

    def __init__(
        self,
        settings: EvaluationSettings,
        bounds: tuple[float, float] = (-1.0, 1.0),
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
    hidden: tuple[int, ...] = (4, 4, 4),
    episodes: int = 5,
    bounds: tuple[float, float] = (-1.0, 1.0),
    *,
    seed: int = 0,
    engine: str | None = None,
    workers: int = 1,
    max_episode_steps: int | None = None,
    activation: str = "tanh",
    gamma: float = 1.0,
) -> MORLProblem:
    """A pymoo Problem for any registered MO-Gymnasium id (``n_var`` = number of weights)."""
    check_env_id(env_id)
    settings = EvaluationSettings(
        env_id=env_id,
        episodes=episodes,
        hidden=tuple(int(h) for h in hidden),
        activation=activation,
        max_episode_steps=max_episode_steps,
        gamma=gamma,
        engine=engine or DEFAULT_ENGINE,
        workers=workers,
    )
    return MORLProblem(settings, bounds=bounds, seed=seed)
