"""The fast engine: a whole population's episodes in lockstep, forward passes batched.

One call runs every (policy, episode) pair of the call at once, as a *task*. At each time
step the live tasks' observations go through the policy network together, one
``np.matmul`` per layer over per-task weight stacks (shape ``(tasks, fan_in, fan_out)``,
each task's slice the same matrix-vector product the reference computes, so the actions
are bit-identical), then every live environment advances; finished episodes leave the
batch. The paper's seven MuJoCo environments are stepped directly in MuJoCo
(:mod:`.mujoco_direct`, on ``settings.workers`` threads); any other id runs the same loop
over real environment objects. Results do not depend on the number of workers.
"""

from __future__ import annotations

import numpy as np

from ..core import envs
from ..core.policies import ACTIVATIONS, PolicySpec
from ..core.seeding import action_generator, episode_reset_seed
from .contract import (
    DIVERGED_RETURN,
    STATE_FIELDS,
    Evaluation,
    EvaluationSettings,
    diverged,
    states_of,
)
from .gym_engine import instability_count
from .mujoco_direct import DirectSimulation, direct_family

# Most real environment objects the generic path keeps at once.
_MAX_ENVIRONMENT_OBJECTS = 64

# Rebuild the weight stacks once fewer than this share of their rows is still live, or at
# every change once they hold this few rows (a small copy, and the forward pass then needs
# no scatter and gather).
_COMPACT_BELOW = 0.75
_SMALL = 64


class PopulationPolicy:
    """The policies of all tasks as per-task weight stacks, compacted as tasks finish."""

    def __init__(self, spec: PolicySpec, weights: np.ndarray, policy_of_task: np.ndarray):
        self.spec = spec
        self.weights = weights
        self.policy_of_task = policy_of_task
        self.activation = ACTIVATIONS[spec.activation]
        self._stack(np.arange(len(policy_of_task)))

    def _stack(self, tasks: np.ndarray) -> None:
        self._rows = tasks
        weights = self.weights[self.policy_of_task[tasks]]
        layers = self.spec.unflatten(weights)
        self._layers = [(w, b[:, None, :]) for w, b in layers]
        self._normaliser = self.spec.normaliser(weights)

    def logits(self, tasks: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``f_theta(s)`` of each task's policy for observations ``obs``, one row per task."""
        rows = len(self._rows)
        if len(tasks) != rows and (len(tasks) < _COMPACT_BELOW * rows or rows <= _SMALL):
            self._stack(tasks)
            rows = len(tasks)
        position = None
        if rows == len(tasks):
            h = self.spec.normalise(obs, self._normaliser)[:, None, :]
        else:  # rows of finished tasks stay in the stacks until the next compaction
            position = np.searchsorted(self._rows, tasks)
            h = np.zeros((rows, 1, obs.shape[1]))
            h[position, 0] = obs
            if self._normaliser is not None:
                h[:, 0] = self.spec.normalise(h[:, 0], self._normaliser)
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            h = np.matmul(h, w)
            h += b
            if i < last:
                h = self.activation(h)
        return h[:, 0, :] if position is None else h[position, 0, :]


class ActionUniforms:
    """The uniform numbers of the discrete action heads: stream ``action_generator(seed, j)``."""

    _CHUNK = 1024

    def __init__(self, seed: int, episodes: int, limit: int | None):
        self.generators = [action_generator(seed, j) for j in range(episodes)]
        self.size = limit if limit is not None else self._CHUNK
        self.table = np.stack([g.random(self.size) for g in self.generators])

    def at(self, episode: np.ndarray, t: int) -> np.ndarray:
        while t >= self.table.shape[1]:
            more = np.stack([g.random(self._CHUNK) for g in self.generators])
            self.table = np.concatenate([self.table, more], axis=1)
        return self.table[episode, t]


class EnvironmentObjects:
    """The generic path: one real environment object per task, stepped in lockstep."""

    def __init__(
        self, settings: EvaluationSettings, n_tasks: int, first_env, spec: PolicySpec
    ) -> None:
        self._instability_count = instability_count
        self.envs = [first_env] + [
            envs.make_env(settings.env_id, settings.max_episode_steps) for _ in range(n_tasks - 1)
        ]
        self.n_objectives = int(np.prod(first_env.unwrapped.reward_space.shape))
        self.discrete = spec.action_type == "discrete"
        self._warnings = np.zeros(n_tasks, dtype=np.int64)

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def reset(self, ids: np.ndarray, reset_seeds: list[int]) -> np.ndarray:
        rows = []
        for k, seed in zip(ids, reset_seeds, strict=True):
            obs, _ = self.envs[k].reset(seed=int(seed))
            self._warnings[k] = self._instability_count(self.envs[k])
            rows.append(np.ravel(np.asarray(obs, dtype=np.float64)))
        return np.stack(rows)

    def step(self, ids: np.ndarray, actions: np.ndarray):
        obs_rows, rewards, done, unstable = [], [], [], []
        for k, action in zip(ids, actions, strict=True):
            env = self.envs[k]
            obs, reward, terminated, truncated, _ = env.step(
                int(action) if self.discrete else action
            )
            obs_rows.append(np.ravel(np.asarray(obs, dtype=np.float64)))
            rewards.append(np.asarray(reward, dtype=np.float64))
            done.append(terminated or truncated)
            unstable.append(self._instability_count(env) > self._warnings[k])
        obs, reward = np.stack(obs_rows), np.stack(rewards)
        return obs, reward, np.array(done), diverged(obs, reward, np.array(unstable))


def run_lockstep(
    simulation,
    spec: PolicySpec,
    weights: np.ndarray,
    seed: int,
    episodes: int,
    limit: int | None,
    gamma: float,
    records_states: bool = False,
) -> Evaluation:
    """Run every (policy, episode) task to its end; the engine contract's returns (and, with
    ``records_states``, each task's sums of the states its policy acted on, in step order, as
    the reference loop adds them)."""
    n_tasks = len(weights) * episodes
    episode_of_task = np.tile(np.arange(episodes), len(weights))
    policy = PopulationPolicy(spec, weights, np.repeat(np.arange(len(weights)), episodes))
    discrete = spec.action_type == "discrete"
    uniforms = ActionUniforms(seed, episodes, limit) if discrete else None

    live = np.arange(n_tasks)
    reset_seeds = [episode_reset_seed(seed, j) for j in range(episodes)]
    obs = simulation.reset(live, [reset_seeds[j] for j in episode_of_task])
    returns = np.empty((n_tasks, simulation.n_objectives))
    total = np.zeros_like(returns)  # the live tasks' returns so far, in the order of ``live``
    diverged = np.zeros(n_tasks, dtype=bool)
    lengths = np.zeros(n_tasks, dtype=np.int64)
    recorded = None
    if records_states:
        recorded = (
            np.zeros(n_tasks, dtype=np.int64),
            np.zeros((n_tasks, spec.obs_dim)),
            np.zeros((n_tasks, spec.obs_dim)),
        )
    # every task starts at step 0, so one discount (gamma ** t, by repeated products) serves all
    discount = 1.0
    steps = t = 0
    with np.errstate(all="ignore"):
        while live.size:
            if recorded is not None:
                recorded[0][live] += 1
                recorded[1][live] += obs
                recorded[2][live] += obs * obs
            logits = policy.logits(live, obs)
            u = None if uniforms is None else uniforms.at(episode_of_task[live], t)
            actions = spec.actions(logits, u)
            obs, reward, done, bad = simulation.step(live, actions)
            t += 1
            steps += live.size
            total += discount * reward
            discount *= gamma
            finished = bad | done
            if limit is not None and t >= limit:
                finished[:] = True
            if finished.any():
                total[bad] = DIVERGED_RETURN
                diverged[live[bad]] = True
                returns[live[finished]] = total[finished]
                lengths[live[finished]] = t
                keep = ~finished
                live, total, obs = live[keep], total[keep], obs[keep]
    shape = (len(weights), episodes)
    states = None
    if recorded is not None:  # a diverged episode adds no states
        counts, sums, squares = (
            np.where(diverged.reshape(-1, *[1] * (r.ndim - 1)), 0, r).reshape(*shape, *r.shape[1:])
            for r in recorded
        )
        states = (counts, sums, squares)
    return Evaluation(
        returns=returns.reshape(*shape, -1),
        steps=int(steps),
        diverged=int(diverged.sum()),
        lengths=lengths.reshape(shape),
        diverged_episodes=diverged.reshape(shape),
        **states_of(states),
    )


def evaluate(settings: EvaluationSettings, weights: np.ndarray, seed: int) -> Evaluation:
    """Evaluate each policy on ``settings.episodes`` seeded episodes, all in one lockstep run."""
    n_tasks = len(weights) * settings.episodes
    if n_tasks == 0:
        n_objectives = envs.describe(settings.env_id)[2]
        shape = (0, settings.episodes)
        obs_dim = int(np.prod(envs.describe(settings.env_id)[0].shape or ()))
        return Evaluation(
            returns=np.zeros((*shape, n_objectives)),
            steps=0,
            lengths=np.zeros(shape, dtype=np.int64),
            diverged_episodes=np.zeros(shape, dtype=bool),
            **states_of(
                (
                    np.zeros(shape, dtype=np.int64),
                    np.zeros((*shape, obs_dim)),
                    np.zeros((*shape, obs_dim)),
                )
                if settings.records_states
                else None
            ),
        )
    family = direct_family(settings.env_id)
    if family is not None:
        spec = settings.policy_spec(family.env.observation_space, family.env.action_space)
        limit = envs.episode_limit(settings.env_id, settings.max_episode_steps)
        simulation = DirectSimulation(family, n_tasks, settings.workers)
        try:
            return run_lockstep(
                simulation,
                spec,
                weights,
                seed,
                settings.episodes,
                limit,
                settings.gamma,
                settings.records_states,
            )
        finally:
            simulation.close()
    env = envs.make_env(settings.env_id, settings.max_episode_steps)
    spec = settings.policy_spec(env.observation_space, env.action_space)
    # Real environment objects, truncated by their own time limits; at most
    # _MAX_ENVIRONMENT_OBJECTS of them at once, policies taken in groups.
    group = max(1, _MAX_ENVIRONMENT_OBJECTS // settings.episodes)
    objects = EnvironmentObjects(settings, min(len(weights), group) * settings.episodes, env, spec)
    try:
        parts = [
            run_lockstep(
                objects,
                spec,
                weights[i : i + group],
                seed,
                settings.episodes,
                None,
                settings.gamma,
                settings.records_states,
            )
            for i in range(0, len(weights), group)
        ]
    finally:
        objects.close()
    joined = {
        name: np.concatenate([getattr(p, name) for p in parts])
        for name in ("lengths", "diverged_episodes", *STATE_FIELDS)
        if getattr(parts[0], name) is not None
    }
    return Evaluation(
        returns=np.concatenate([p.returns for p in parts]),
        steps=sum(p.steps for p in parts),
        diverged=sum(p.diverged for p in parts),
        **joined,
    )
