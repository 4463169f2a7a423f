"""What a run needs of the machine's memory, estimated from its settings before any work.

The estimate of a run (:func:`run_memory`) counts what grows with the settings: the search
state (the swarm or population, offspring, personal bests, leaders and archive, as weight
vectors), the engine's buffers (one weight stack row, one simulation state and the forward
pass of every (policy, episode) task of a generation), the recorded fronts of every generation,
and a fixed share for the interpreter and the simulator. It is an estimate meant to catch
settings that cannot fit (``--pop-size 1000000000``, ``--hidden 100000,100000``) in one line
before any work, not a budget: a setting that passes may still need somewhat more.
"""

from __future__ import annotations

from dataclasses import dataclass

from .envs import describe
from .errors import UserError
from .machine import available_memory, format_bytes
from .policies import PolicySpec
from .testproblems import TEST_PROBLEMS

# A Python process with MuJoCo, Gymnasium and pymoo loaded, before any run-dependent memory.
PROCESS_BYTES = 300 * 2**20
# Per pymoo Individual (the objects that hold a population's members), besides its arrays.
INDIVIDUAL_BYTES = 2048
# Per (policy, episode) task of the engine, besides its weights: simulation state rows,
# observations, rewards, returns and bookkeeping, in float64 (a generous share).
TASK_FLOATS = 512
# Copies of the population's weight vectors alive at once (swarm, offspring, personal bests,
# leaders, velocities, the population pymoo keeps, survival's merge of parents and offspring).
POPULATION_COPIES = 8
ARCHIVE_SIZE = 100  # the archive bound of OMOPSO-RL (the MOEAs keep less)


@dataclass(frozen=True)
class MemoryEstimate:
    """Bytes a run needs, by part."""

    search: int
    engine: int
    history: int
    process: int = PROCESS_BYTES

    @property
    def total(self) -> int:
        return self.search + self.engine + self.history + self.process

    def largest(self) -> str:
        parts = {
            "the population's weights": self.search,
            "the engine's buffers": self.engine,
            "the recorded fronts": self.history,
        }
        return max(parts, key=lambda name: parts[name])


def run_memory(
    n_weights: int,
    n_objectives: int,
    pop_size: int,
    episodes: int,
    generations: int,
    widest_layer: int,
    held_out_episodes: int = 0,
) -> MemoryEstimate:
    """The memory estimate of one run (see the module docstring); the held-out evaluation of
    the final set (at most the archive) runs after the search, so only the larger counts."""
    members = POPULATION_COPIES * pop_size + ARCHIVE_SIZE
    search = 8 * members * n_weights + INDIVIDUAL_BYTES * members
    final_set = max(pop_size, ARCHIVE_SIZE)
    tasks = max(pop_size * episodes, final_set * held_out_episodes)
    engine = 8 * tasks * (n_weights + 2 * widest_layer + TASK_FLOATS)
    front = max(pop_size, ARCHIVE_SIZE)
    history = (generations + 1) * (8 * front * n_objectives + 512)
    return MemoryEstimate(search, engine, history)


def spec_memory(spec) -> MemoryEstimate:
    """:func:`run_memory` of a :class:`~omopso_rl.run.runner.RunSpec` (reads the environment)."""
    if spec.env_id in TEST_PROBLEMS:  # decision vectors, no episodes
        n_var, n_objectives = TEST_PROBLEMS[spec.env_id]
        return run_memory(n_var, n_objectives, spec.pop_size, 1, spec.generations, 1)
    observation_space, action_space, n_objectives = describe(spec.env_id)
    policy = PolicySpec.from_spaces(observation_space, action_space, spec.hidden, spec.activation)
    return run_memory(
        policy.n_weights,
        n_objectives,
        spec.pop_size,
        spec.episodes,
        spec.generations,
        max(policy.layer_sizes),
        getattr(spec, "held_out_episodes", 0),
    )


def check_memory(spec, parallel: int = 1, available: int | None = None) -> MemoryEstimate:
    """Raise a one-line UserError if one run of ``spec`` cannot fit in the available memory.

    Returns the estimate; ``parallel`` runs at once are only reported by :func:`fitting_workers`.
    """
    estimate = spec_memory(spec)
    available = available_memory() if available is None else available
    if estimate.total > available:
        raise UserError(
            f"{spec.env_id} with pop_size {spec.pop_size}, hidden {list(spec.hidden)}, "
            f"{spec.episodes} episodes, {spec.generations} generations and "
            f"{getattr(spec, 'held_out_episodes', 0)} held-out episodes needs about "
            f"{format_bytes(estimate.total)} of memory (mostly {estimate.largest()}), "
            f"more than the {format_bytes(available)} available"
        )
    return estimate
