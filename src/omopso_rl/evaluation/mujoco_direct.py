"""The paper's seven MuJoCo environments, stepped directly in MuJoCo, many episodes at once.

:func:`direct_family` finds the family (:mod:`.families`) that reproduces an id's
MO-Gymnasium environment bit for bit, or ``None``, and the engine then falls back to stepping
real environment objects. A :class:`DirectSimulation` runs the episodes of one family on one
physics backend (:mod:`.physics`): :class:`~.physics.BatchPhysics` for the families whose
observation needs no contact forces, with the family's compiled kernel where it has one, and
:class:`~.physics.ThreadedPhysics` for Ant and Humanoid.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from gymnasium.utils import seeding

from ..core.envs import make_env
from .contract import diverged
from .families import Family, family_of
from .physics import BatchPhysics, ThreadedPhysics, ids32


class _Rows(dict):
    """The rows ``ids`` of the physics fields, gathered on first use."""

    def __init__(self, fields: dict, ids: np.ndarray) -> None:
        super().__init__()
        self._source, self._ids = fields, ids

    def __missing__(self, name: str) -> np.ndarray:
        rows = self[name] = self._source[name][self._ids]
        return rows


class DirectSimulation:
    """Episodes of one family on one physics backend, addressed by task index."""

    def __init__(self, family: Family, n_tasks: int, workers: int) -> None:
        self.family = family
        self.n_objectives = family.n_objectives
        backend = ThreadedPhysics if family.needs_contact_forces else BatchPhysics
        self.physics = backend(family.model, n_tasks, workers, family.fields)
        self._kernel = family.kernel if backend is BatchPhysics else None
        if self._kernel is not None:
            self._parameters = family.kernel_parameters()
            self._x_before = np.zeros(n_tasks)  # each row's x position before its next step

    def close(self) -> None:
        close = getattr(self.physics, "close", None)
        if close is not None:
            close()

    def _fields(self, ids: np.ndarray) -> _Rows:
        return _Rows(self.physics.field, ids)

    def reset(self, ids: np.ndarray, reset_seeds: list[int]) -> np.ndarray:
        """Reset task ``ids[i]`` with ``env.reset(seed=reset_seeds[i])``; their observations."""
        starts = {}
        for seed in set(reset_seeds):
            np_random, _ = seeding.np_random(int(seed))
            starts[seed] = self.family.reset_state(np_random)
        qpos = np.stack([starts[s][0] for s in reset_seeds])
        qvel = np.stack([starts[s][1] for s in reset_seeds])
        self.physics.reset(ids, qpos, qvel)
        fields = self._fields(ids)
        if self._kernel is not None:
            self._x_before[ids] = self.family.before_step(fields)
        return self.family.observe(fields)

    def step(self, ids: np.ndarray, actions: np.ndarray):
        """(observations, float64 rewards, terminated, bad) for tasks ``ids`` after
        ``actions``; ``bad``: unstable, or a non-finite observation or reward."""
        family = self.family
        ctrl = family.controls(actions)
        if self._kernel is not None:
            rows, physics = ids32(ids), self.physics
            assert isinstance(physics, BatchPhysics)  # the only backend with a kernel
            physics.advance(rows, ctrl, family.frame_skip)
            return self._kernel(
                *physics.kernel_inputs(), rows, ctrl, self._x_before, *self._parameters
            )
        before = family.before_step(self._fields(ids))
        unstable = self.physics.step(ids, ctrl, family.frame_skip)
        fields = self._fields(ids)
        obs = family.observe(fields)
        reward, terminated = family.reward(fields, before, ctrl)
        reward = reward.astype(np.float64)
        return obs, reward, terminated, diverged(obs, reward, unstable)


@lru_cache(maxsize=32)
def direct_family(env_id: str) -> Family | None:
    """The family reproducing ``env_id``'s environment, or None; made once per id (its
    environment object is only read, so calls and threads can share it)."""
    env = make_env(env_id)
    family = family_of(env.unwrapped)
    if family is None:
        env.close()
    return family
