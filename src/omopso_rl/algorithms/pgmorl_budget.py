"""PGMORL's budget in environment steps and its schedule scaled to it (docs/pgmorl.md).

A PGMORL job may spend the environment steps of the OMOPSO-RL job with the same settings
(:func:`budget`); :func:`schedule_for` scales morl-baselines' reference schedule to it, the
evaluation steps (PGMORL's own and ours) reserved first. Also here: which environments PGMORL
runs on, its options and their checks, and its default origin. Nothing here needs torch or
morl-baselines; the training adapter is :mod:`omopso_rl.algorithms.pgmorl`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

from ..core import envs
from ..core.errors import UserError

# PGMORL's sizes: 6 agents by default (its 6 warm-up weights, delta_weight 0.2) on 4 vector
# envs, each policy evaluation 5 episodes (MOPolicy.policy_eval's default).
POP_SIZE = 6
NUM_ENVS = 4
EVAL_EPISODES = 5


@dataclass(frozen=True)
class Schedule:
    """PGMORL's schedule: iterations of ``NUM_ENVS * steps_per_iteration`` steps per agent."""

    steps_per_iteration: int
    warmup_iterations: int
    evolutionary_iterations: int
    generations: int  # evolutionary generations after the warm-up
    population: int = POP_SIZE  # PGMORL's agents

    @property
    def iterations(self) -> int:
        return self.warmup_iterations + self.generations * self.evolutionary_iterations

    @property
    def rounds(self) -> int:
        """Evaluation rounds: the initial one, after the warm-up, after each generation."""
        return self.generations + 2

    @property
    def training_steps(self) -> int:
        return self.population * NUM_ENVS * self.steps_per_iteration * self.iterations

    def evaluation_steps(self, limit: int, episodes: int) -> int:
        """At most: PGMORL's own evaluations and ours, every agent at every round."""
        return self.rounds * self.population * (EVAL_EPISODES + episodes) * limit

    def total_steps(self, limit: int, episodes: int) -> int:
        """An upper bound of the run's environment steps (training steps are exact)."""
        return self.training_steps + self.evaluation_steps(limit, episodes)


# morl-baselines' defaults and its HalfCheetah example (5e6 steps): 80 warm-up iterations of
# 2048 steps per env, then generations of 20 iterations; 5e6 steps give 2 generations.
REFERENCE = Schedule(
    steps_per_iteration=2048, warmup_iterations=80, evolutionary_iterations=20, generations=2
)
# The smallest schedule of the shrunk reference shape (4 warm-up, 2 generations of 1).
SMALLEST = Schedule(
    steps_per_iteration=8, warmup_iterations=4, evolutionary_iterations=1, generations=2
)

# Per-step lower bounds of the rewards, for PGMORL's ``origin`` (its performance buffer
# drops a policy below the origin in every objective) and its hypervolume reference point:
# energy is -sum(a^2) at the action bounds; the other objectives are velocities or heights.
_FLOOR = -10.0


# option -> what it sets (docs/pgmorl.md)
OPTIONS = {
    "total_steps": "the step budget (default: the equivalent OMOPSO-RL run's, see budget())",
    "origin": "PGMORL's origin and hypervolume reference point (default: origin())",
    "discount": "PGMORL's own discount factor (PPO and its selection; default 0.995)",
    "population": "PGMORL's agents (default 6; its weight spacing is 1 / (population - 1))",
    # a schedule given whole replaces the rule; it must fit the budget
    "steps_per_iteration": "steps per vector env and iteration",
    "warmup_iterations": "iterations of the warm-up",
    "evolutionary_iterations": "iterations of each generation",
    "generations": "evolutionary generations",
}
SCHEDULE_OPTIONS = (
    "steps_per_iteration",
    "warmup_iterations",
    "evolutionary_iterations",
    "generations",
)


def check_settings(spec) -> None:
    """Raise a one-line UserError unless PGMORL can run ``spec``: its environment, its
    options and a schedule within its budget."""
    describe_env(spec.env_id)
    unknown = sorted(set(spec.algorithm_options) - set(OPTIONS))
    if unknown:
        raise UserError(
            f"unknown option {', '.join(map(repr, unknown))} for algorithm 'pgmorl'; "
            f"known: {', '.join(sorted(OPTIONS))}"
        )
    options = dict(spec.algorithm_options)
    origin = options.get("origin")
    if origin is not None and (
        not isinstance(origin, (list, tuple))
        or len(origin) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    ):
        raise UserError(f"pgmorl option origin must be a list of 2 numbers, got {origin!r}")
    total = options.get("total_steps")
    if total is not None and (not isinstance(total, int) or isinstance(total, bool) or total < 1):
        raise UserError(f"pgmorl option total_steps must be a positive integer, got {total!r}")
    population = options.get("population", POP_SIZE)
    if not isinstance(population, int) or isinstance(population, bool) or population < 4:
        raise UserError(
            f"pgmorl option population must be an integer >= 4 (its predictor fits 4 neighbours), got {population!r}"
        )
    discount = options.get("discount", 0.995)
    if not isinstance(discount, (int, float)) or not 0.0 < discount <= 1.0:
        raise UserError(f"pgmorl option discount must lie in (0, 1], got {discount!r}")
    schedule_for(spec)


def describe_env(env_id: str) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The spaces of ``env_id``, refused unless PGMORL handles it (2 objectives, Box actions)."""
    observation_space, action_space, n_objectives = envs.describe(env_id)
    if not isinstance(action_space, gym.spaces.Box) or not isinstance(
        observation_space, gym.spaces.Box
    ):
        raise UserError(
            f"pgmorl needs continuous (Box) observations and actions; {env_id} has "
            f"{type(action_space).__name__} actions"
        )
    if n_objectives != 2:
        raise UserError(
            f"pgmorl is run on 2-objective environments; {env_id} has {n_objectives} objectives"
        )
    return observation_space, action_space


def limit_of(spec) -> int:
    limit = envs.episode_limit(spec.env_id, spec.max_episode_steps)
    if limit is None:
        raise UserError(f"pgmorl needs an episode limit; {spec.env_id} has none: set one")
    return int(limit)


def budget(spec) -> int:
    """Environment steps of the OMOPSO-RL run with the same settings, at most.

    ``pop_size * (generations + 1) * episodes * episode limit``: every evaluation of that run
    is ``episodes`` episodes of at most ``limit`` steps. Environments without termination
    (mo-halfcheetah, mo-swimmer) always run to the limit, so there it is the exact figure.
    """
    total = spec.algorithm_options.get("total_steps")
    if total is not None:
        return int(total)
    return spec.pop_size * (spec.generations + 1) * spec.episodes * limit_of(spec)


def schedule_for(spec) -> Schedule:
    """PGMORL's schedule for the budget of ``spec`` (the rule of docs/pgmorl.md).

    Evaluation steps (PGMORL's and ours) are reserved first. With room for the reference
    schedule, generations are added as morl-baselines does for a larger budget; with less,
    the warm-up and generation lengths shrink in the reference proportions (4:1, two
    generations); below 6 iterations, the iterations get shorter.
    """
    limit, episodes = limit_of(spec), spec.episodes
    steps = budget(spec)
    options = spec.algorithm_options
    population = int(options.get("population", POP_SIZE))
    reference = replace(REFERENCE, population=population)
    smallest = replace(SMALLEST, population=population)
    per_iteration = population * NUM_ENVS * REFERENCE.steps_per_iteration

    def fits(schedule: Schedule) -> bool:
        return schedule.total_steps(limit, episodes) <= steps

    given = [key for key in SCHEDULE_OPTIONS if key in options]
    if given:
        if len(given) != len(SCHEDULE_OPTIONS):
            raise UserError(
                f"pgmorl: a schedule is given whole ({', '.join(SCHEDULE_OPTIONS)}), "
                f"got only {', '.join(given)}"
            )
        values = {key: options[key] for key in SCHEDULE_OPTIONS}
        if not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in values.values()
        ):
            raise UserError(f"pgmorl schedule options must be positive integers, got {values}")
        schedule = Schedule(population=population, **values)
        if not fits(schedule):
            raise UserError(
                f"pgmorl: the given schedule needs up to {schedule.total_steps(limit, episodes)} "
                f"steps, over the budget of {steps}"
            )
        return schedule

    if fits(reference):
        schedule = reference
        while fits(replace(schedule, generations=schedule.generations + 1)):
            schedule = replace(schedule, generations=schedule.generations + 1)
        return schedule
    room = steps - reference.evaluation_steps(limit, episodes)
    iterations = room // per_iteration if room > 0 else 0
    if iterations >= 6:
        generation = max(
            1, round(iterations * REFERENCE.evolutionary_iterations / REFERENCE.iterations)
        )
        return replace(
            reference,
            warmup_iterations=iterations - 2 * generation,
            evolutionary_iterations=generation,
        )
    n = room // (population * NUM_ENVS * smallest.iterations) if room > 0 else 0
    if n < smallest.steps_per_iteration:
        raise UserError(
            f"a step budget of {steps} is too small for pgmorl on {spec.env_id} "
            f"(at least {smallest.total_steps(limit, episodes)} steps with episodes of "
            f"{limit} steps)"
        )
    return replace(smallest, steps_per_iteration=int(n))


def minibatches(schedule: Schedule) -> int:
    """PGMORL's 32 minibatches per PPO epoch, fewer for short iterations (at least 8 samples
    each: PPO normalises advantages within a minibatch)."""
    return max(1, min(32, NUM_ENVS * schedule.steps_per_iteration // 8))


def origin(spec, discount: float) -> np.ndarray:
    """PGMORL's default origin: the discounted return of the worst per-step rewards.

    Energy (``-sum(a^2)``) at its bound at the action limits, every other objective (a
    velocity or a height) at -10 per step, summed over a whole episode with PGMORL's
    discount, so that every policy lies above it.
    """
    _, action_space = describe_env(spec.env_id)
    names = envs.objective_names(spec.env_id, 2)
    bound = np.maximum(np.abs(action_space.low), np.abs(action_space.high))
    energy = -float(np.sum(bound**2))
    horizon = float(np.sum(discount ** np.arange(limit_of(spec))))
    return np.array([(energy if n == "energy" else _FLOOR) * horizon for n in names])
