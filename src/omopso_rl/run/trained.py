"""A trained run as a researcher uses it: its policies, callable on observations, and its episodes.

``load_run(path)`` reads a run folder (any algorithm's, PGMORL's included) and gives a
:class:`TrainedRun`: its :class:`Policy` objects (one per row of ``front.csv``), their front and
held-out returns, and the settings the run evaluated them with. A policy acts on one
observation (``policy(obs)``): a continuous policy is deterministic; a discrete one samples its
action from the softmax of its outputs (``greedy=True``: the most probable action).

``policy.rollout(env, episode)`` plays one episode in an environment made by the caller, e.g.
``mo_gymnasium.make(run.env_id, max_episode_steps=run.settings.max_episode_steps)``, and returns
its discounted vector return. Given one of the run's :class:`Episode` objects
(``run.held_out_episodes()``, ``run.training_episodes(k)``) it resets the environment and draws
a discrete policy's actions exactly as the engine did, so that the mean of its held-out
rollouts is the run's ``held_out.csv`` row (:mod:`omopso_rl.core.seeding`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import gymnasium as gym
import numpy as np

from ..core.envs import make_env
from ..core.errors import UserError
from ..core.policies import PolicySpec, softmax
from ..core.seeding import action_generator, call_seed, episode_reset_seed, evaluation_seed
from ..core.testproblems import maximised
from ..evaluation import EvaluationSettings, evaluate
from ..evaluation.contract import DIVERGED_RETURN
from ..evaluation.gym_engine import instability_count
from .folder import RunRecord
from .folder import load_run as load_record
from .held_out import settings_of


@dataclass(frozen=True)
class Episode:
    """One episode of an engine call: ``env.reset(seed=reset_seed)``, and a discrete policy's
    actions drawn from the stream of ``(call_seed, index)``."""

    call_seed: int  # the seed of the evaluation call
    index: int  # the episode's number within the call

    @property
    def reset_seed(self) -> int:
        """The seed the engine passes to ``env.reset`` for this episode."""
        return episode_reset_seed(self.call_seed, self.index)

    def action_stream(self) -> np.random.Generator:
        """A fresh generator of the uniform numbers that pick a discrete policy's actions."""
        return action_generator(self.call_seed, self.index)


def episodes_of(seed: int, episodes: int) -> list[Episode]:
    """The ``episodes`` episodes of an engine call with seed ``seed``."""
    return [Episode(int(seed), j) for j in range(episodes)]


@dataclass(frozen=True, eq=False)
class Policy:
    """One trained policy: its network and flat weights, and the returns the run measured.

    ``policy(obs)`` gives the action for one observation: an array for continuous actions,
    an ``int`` for discrete ones (sampled; ``greedy=True`` takes the most probable action).
    """

    spec: PolicySpec  # the architecture (core/policies.py documents the flat layout)
    weights: np.ndarray  # (n_weights,) the flat weight vector
    index: int  # its row in front.csv and policies.npz
    front_returns: np.ndarray  # (m,) the training returns (front.csv's row), maximised
    held_out_returns: np.ndarray | None  # (m,) held_out.csv's row; None where absent
    gamma: float = 1.0  # the run's discount, which rollout() applies

    @cached_property
    def layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The network's layers ``(W, b)``, from input to output."""
        return self.spec.unflatten(self.weights)

    @cached_property
    def normaliser(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The observation ``(mean, std)`` the policy normalises with; None without one."""
        return self.spec.normaliser(self.weights)

    @property
    def discrete(self) -> bool:
        """Whether the policy's actions are discrete."""
        return self.spec.action_type == "discrete"

    def logits(self, obs) -> np.ndarray:
        """The network's outputs ``f_theta(s)`` for one observation (normalised first where the
        policy normalises its observations)."""
        obs = np.ravel(np.asarray(obs, dtype=np.float64))
        if obs.shape != (self.spec.obs_dim,):
            raise UserError(
                f"the policy takes {self.spec.obs_dim} observations, got {obs.shape[0]}"
            )
        return self.spec.logits(self.layers, self.spec.normalise(obs, self.normaliser))

    def probabilities(self, obs) -> np.ndarray:
        """A discrete policy's action probabilities for one observation."""
        if not self.discrete:
            raise UserError("a continuous policy has no action probabilities")
        return softmax(self.logits(obs))

    def __call__(
        self,
        obs,
        *,
        greedy: bool = False,
        rng: np.random.Generator | None = None,
        uniform: float | None = None,
    ):
        """The action for ``obs``. A discrete policy samples it with ``uniform`` (a number in
        [0, 1), by inverse CDF, as the engine does), else with ``rng`` (default: a fresh
        unseeded generator), or takes the most probable action with ``greedy``."""
        logits = self.logits(obs)
        if not self.discrete:
            return self.spec.actions(logits)
        if greedy:
            return int(np.argmax(logits))
        if uniform is None:
            uniform = float((rng or np.random.default_rng()).random())
        return int(self.spec.actions(logits, np.asarray(uniform)))

    def predict(self, obs, deterministic: bool = True):
        """Stable-Baselines' form: ``(action, None)``; ``deterministic`` is ``greedy``."""
        return self(obs, greedy=deterministic), None

    def rollout(
        self,
        env: gym.Env,
        episode: Episode | int,
        *,
        greedy: bool = False,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Play one episode in ``env`` and return its discounted vector return (reward units).

        ``episode``: one of the run's :class:`Episode` objects (the engine's reset seed and,
        for a discrete policy, its action stream: the engine's return exactly), or a plain reset
        seed (a discrete policy then samples with ``rng``, or acts greedily). An episode whose
        simulation diverges (a non-finite observation or reward, an unstable MuJoCo state)
        returns the engine's diverged return in every objective.
        """
        stream = None
        if isinstance(episode, Episode):
            reset_seed = episode.reset_seed
            stream = episode.action_stream()
        else:
            reset_seed = int(episode)
            stream = rng or np.random.default_rng()
        obs, _ = env.reset(seed=reset_seed)
        before = instability_count(env)
        total: np.ndarray | None = None
        discount = 1.0
        while True:
            if self.discrete:
                uniform = float(stream.random())  # drawn every step, as the engine does
                action = self(obs, greedy=True) if greedy else self(obs, uniform=uniform)
            else:
                action = self(obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            reward = np.asarray(reward, dtype=np.float64)
            if total is None:
                total = np.zeros_like(reward)
            if (
                not np.all(np.isfinite(reward))
                or not np.all(np.isfinite(obs))
                or instability_count(env) > before
            ):
                return np.full_like(total, DIVERGED_RETURN)
            total += discount * reward
            discount *= self.gamma
            if terminated or truncated:
                return total


@dataclass(frozen=True, eq=False)
class TrainedRun:
    """A run folder, read: its policies, returns, settings and episodes."""

    record: RunRecord  # the folder as :func:`omopso_rl.run.folder.load_run` reads it
    settings: EvaluationSettings  # how the run evaluated its policies (training episodes)
    policies: tuple[Policy, ...]

    @property
    def path(self) -> Path | None:
        return self.record.path

    @property
    def env_id(self) -> str:
        return self.record.env_id

    @property
    def algorithm(self) -> str:
        return self.record.algorithm

    @property
    def config(self) -> dict:
        """config.json, as it lies on disk."""
        return self.record.config

    @property
    def objective_names(self) -> list[str]:
        return list(self.record.objective_names)

    @property
    def front(self) -> np.ndarray:
        """(k, m) the front's training returns (front.csv), maximised."""
        return maximised(self.record.front, self.record.config)

    @property
    def held_out(self) -> np.ndarray | None:
        """(k, m) the held-out mean returns (held_out.csv); None where the run has none."""
        return self.record.held_out

    def __len__(self) -> int:
        return len(self.policies)

    def __getitem__(self, index: int) -> Policy:
        return self.policies[index]

    def __iter__(self):
        return iter(self.policies)

    def make_env(self) -> gym.Env:
        """A fresh environment of the run, with its episode cap (as the engine makes it)."""
        return make_env(self.env_id, self.settings.max_episode_steps)

    def held_out_episodes(self) -> list[Episode]:
        """The episodes of the run's held-out evaluation (config.json's ``held_out`` entry)."""
        info = self.config.get("held_out")
        if info is None:
            raise UserError(
                f"{self.path}: the run has no held-out returns; add them with "
                "`omopso-rl held-out` first"
            )
        return episodes_of(int(info["seed"]), int(info["episodes"]))

    def training_episodes(self, call: int) -> list[Episode]:
        """The episodes of the run's ``call``-th training evaluation call (from 0)."""
        paired = self.config.get("paired")
        basis = int(self.config["seed"] if paired is None else paired["trial_seed"])
        return episodes_of(call_seed(evaluation_seed(basis), call), self.settings.episodes)


def load_run(path: str | Path) -> TrainedRun:
    """The run folder ``path`` as a :class:`TrainedRun` (a one-line UserError where it is no
    complete run folder, or a test problem's, which has no policies)."""
    record = load_record(path)
    if record.policy is None:
        raise UserError(
            f"{path} is a run on a test problem: it holds decision vectors, no policies"
        )
    try:
        settings = replace(settings_of(record.config), policy=record.policy)
    except UserError as error:
        raise UserError(f"{path}: {error}") from None
    held_out = record.held_out
    policies = tuple(
        Policy(
            spec=record.policy,
            weights=np.asarray(record.weights[i], dtype=np.float64),
            index=i,
            front_returns=np.asarray(record.front[i], dtype=np.float64),
            held_out_returns=None if held_out is None else np.asarray(held_out[i]),
            gamma=settings.gamma,
        )
        for i in range(len(record.weights))
    )
    return TrainedRun(record=record, settings=settings, policies=policies)


def evaluate_run(
    run: TrainedRun | str | Path,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    engine: str | None = None,
    workers: int = 1,
) -> np.ndarray:
    """Mean vector returns (k, m) of a run's policies, in reward units, evaluated with the
    run's own settings (environment, episode cap, discount, architecture) by the engine.

    Without ``episodes`` and ``seed`` the run's held-out episodes are evaluated again, which
    gives its ``held_out.csv`` (a run without held-out returns needs both). ``engine``
    replaces the run's engine (the returns are the same on every engine).
    """
    run = run if isinstance(run, TrainedRun) else load_run(run)
    info = run.config.get("held_out")
    if (episodes is None or seed is None) and info is None:
        raise UserError(
            f"{run.path}: the run has no held-out episodes; give evaluate_run episodes and seed"
        )
    if info is not None:
        episodes = int(info["episodes"]) if episodes is None else episodes
        seed = int(info["seed"]) if seed is None else seed
    assert episodes is not None and seed is not None
    settings = replace(run.settings, episodes=int(episodes), workers=workers)
    if engine is not None:
        settings = replace(settings, engine=engine)
    weights = np.stack([p.weights for p in run.policies])
    return evaluate(settings, weights, int(seed)).mean_returns
