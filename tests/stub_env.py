"""A tiny multi-objective environment whose returns are known exactly.

Each step gives the reward vector ``[1, a]`` where ``a`` is the (first) action: the index for
the discrete variant, the value for the continuous one. An episode terminates when the
observation (the step counter) reaches ``terminate_at``, and is truncated by the time limit
otherwise. Reset noise: the first observation is ``0`` plus nothing, so that the return only
depends on the policy and the episode length.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class StubMOEnv(gym.Env):
    """Counter environment with vector reward [1, action]."""

    def __init__(self, discrete: bool = True, terminate_at: int | None = None, nan_at=None):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
        if discrete:
            self.action_space = gym.spaces.Discrete(3)
        else:
            self.action_space = gym.spaces.Box(-2.0, 4.0, (1,), dtype=np.float64)
        self.reward_space = gym.spaces.Box(-np.inf, np.inf, (2,))
        self.reward_dim = 2
        self.discrete = discrete
        self.terminate_at = terminate_at
        self.nan_at = nan_at
        self.t = 0

    def _obs(self):
        return np.array([float(self.t), 1.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        a = float(action) if self.discrete else float(np.asarray(action)[0])
        reward = np.array([1.0, a])
        if self.nan_at is not None and self.t == self.nan_at:
            reward[1] = np.nan
        terminated = self.terminate_at is not None and self.t >= self.terminate_at
        return self._obs(), reward, terminated, False, {}


IDS = {
    "stub-discrete-v0": dict(discrete=True),
    "stub-continuous-v0": dict(discrete=False),
    "stub-terminating-v0": dict(discrete=False, terminate_at=3),
    "stub-nan-v0": dict(discrete=False, nan_at=2),
}


def register() -> None:
    for env_id, kwargs in IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=StubMOEnv, max_episode_steps=5, kwargs=kwargs)
