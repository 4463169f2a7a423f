"""Compiled per-step arithmetic of the Batch families: observation, reward, end of episode.

After each lockstep step, one call per family reads the live simulations' state rows and
returns what the family's numpy methods (:mod:`.families`) compute in some thirty
numpy calls: the observations, the float32 vector rewards (as float64), ``terminated``, and
``bad`` (an instability warning since the reset, or a non-finite observation or reward).
At a few live episodes those numpy calls cost as much as the physics; here they are one
loop. The arithmetic is the numpy expressions' own, operation by operation: the same float32
roundings, the sums of squares in numpy's order (left to right below eight terms), NaN kept
by the clips. ``tests/evaluation/test_kernels.py`` checks the results bit for bit against the numpy
methods.

Every kernel takes ``(qpos, qvel, warnings, after_reset, rows, ctrl, x_before)`` first: the
batch's state views and warning counters (``BatchPhysics.kernel_inputs``), the live rows, the
controls just applied, and the x position of each row before the step, which the kernel
replaces by the new one.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

# mjtWarning indices of the warnings that mean the simulation became unstable
INSTABILITY_WARNINGS = tuple(
    int(getattr(mujoco.mjtWarning, name))
    for name in ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")
)


@njit(cache=True)
def _unstable(warnings, after_reset, row) -> bool:
    count = 0
    for w in INSTABILITY_WARNINGS:
        count += warnings[row, w, 1]
    return count > after_reset[row]


@njit(cache=True)
def _squares(ctrl, i) -> float:
    """``np.sum(np.square(ctrl[i]))`` for fewer than eight controls: left to right."""
    total = 0.0
    for j in range(ctrl.shape[1]):
        total += ctrl[i, j] * ctrl[i, j]
    return total


@njit(cache=True)
def _clip10(v: float) -> float:
    """``np.clip(v, -10, 10)``, NaN kept."""
    if v < -10.0:
        return -10.0
    if v > 10.0:
        return 10.0
    return v


@njit(cache=True)
def _finite_row(a, i) -> bool:
    for j in range(a.shape[1]):
        if not np.isfinite(a[i, j]):
            return False
    return True


@njit(cache=True)
def _observe(qpos, qvel, row, obs, i, skip, clip) -> None:
    """``concatenate([qpos[skip:], qvel or clip(qvel, -10, 10)])``."""
    k = 0
    for j in range(skip, qpos.shape[1]):
        obs[i, k] = qpos[row, j]
        k += 1
    for j in range(qvel.shape[1]):
        obs[i, k] = _clip10(qvel[row, j]) if clip else qvel[row, j]
        k += 1


@njit(cache=True)
def _finish(obs, reward, bad, i, unstable) -> None:
    bad[i] = unstable or not (_finite_row(obs, i) and _finite_row(reward, i))


@njit(cache=True)
def forward_and_energy(qpos, qvel, warnings, after_reset, rows, ctrl, x_before, dt, weight, skip):
    """HalfCheetah (skip 1) and Swimmer (skip 2): [x velocity, control cost ratio]."""
    n = rows.shape[0]
    obs = np.empty((n, qpos.shape[1] - skip + qvel.shape[1]))
    reward = np.empty((n, 2))
    done = np.zeros(n, dtype=np.bool_)
    bad = np.empty(n, dtype=np.bool_)
    for i in range(n):
        row = rows[i]
        x = qpos[row, 0]
        reward[i, 0] = np.float32((x - x_before[row]) / dt)
        reward[i, 1] = np.float32(-(weight * _squares(ctrl, i)) / weight)
        x_before[row] = x
        _observe(qpos, qvel, row, obs, i, skip, False)
        _finish(obs, reward, bad, i, _unstable(warnings, after_reset, row))
    return obs, reward, done, bad


@njit(cache=True)
def walker2d(
    qpos,
    qvel,
    warnings,
    after_reset,
    rows,
    ctrl,
    x_before,
    dt,
    weight,
    min_z,
    max_z,
    min_angle,
    max_angle,
    healthy_reward,
    terminate_when_unhealthy,
):
    """mo-walker2d-v5: [x velocity, control cost ratio] + healthy reward."""
    n = rows.shape[0]
    obs = np.empty((n, qpos.shape[1] - 1 + qvel.shape[1]))
    reward = np.empty((n, 2))
    done = np.empty(n, dtype=np.bool_)
    bad = np.empty(n, dtype=np.bool_)
    for i in range(n):
        row = rows[i]
        x, z, angle = qpos[row, 0], qpos[row, 1], qpos[row, 2]
        healthy = min_z < z and z < max_z and min_angle < angle and angle < max_angle
        bonus = healthy_reward if healthy else 0.0
        velocity = np.float32((x - x_before[row]) / dt)
        cost = np.float32(-(weight * _squares(ctrl, i)) / weight)
        # float32 += float64: the sum in float64, rounded back to float32
        reward[i, 0] = np.float32(np.float64(velocity) + bonus)
        reward[i, 1] = np.float32(np.float64(cost) + bonus)
        done[i] = not healthy and terminate_when_unhealthy
        x_before[row] = x
        _observe(qpos, qvel, row, obs, i, 1, True)
        _finish(obs, reward, bad, i, _unstable(warnings, after_reset, row))
    return obs, reward, done, bad


@njit(cache=True)
def hopper(
    qpos,
    qvel,
    warnings,
    after_reset,
    rows,
    ctrl,
    x_before,
    dt,
    weight,
    init_z,
    min_state,
    max_state,
    min_z,
    max_z,
    min_angle,
    max_angle,
    healthy_reward,
    terminate_when_unhealthy,
    cost_objective,
):
    """mo-hopper-v5 ([x velocity, height, control cost ratio]) and its 2-objective variant
    ([x velocity, height] - control cost), + healthy reward."""
    n = rows.shape[0]
    n_objectives = 3 if cost_objective else 2
    obs = np.empty((n, qpos.shape[1] - 1 + qvel.shape[1]))
    reward = np.empty((n, n_objectives))
    done = np.empty(n, dtype=np.bool_)
    bad = np.empty(n, dtype=np.bool_)
    nq = qpos.shape[1]
    for i in range(n):
        row = rows[i]
        x, z, angle = qpos[row, 0], qpos[row, 1], qpos[row, 2]
        healthy = min_z < z and z < max_z and min_angle < angle and angle < max_angle
        for j in range(2, nq + qvel.shape[1]):
            v = qpos[row, j] if j < nq else qvel[row, j - nq]
            if not (min_state < v and v < max_state):
                healthy = False
        survive = np.float32(healthy_reward if healthy else 0.0)
        velocity = np.float32((x - x_before[row]) / dt)
        height = np.float32(10 * (z - init_z))
        if cost_objective:
            cost = np.float32(-(weight * _squares(ctrl, i)) / weight)
            reward[i, 0] = velocity + survive
            reward[i, 1] = height + survive
            reward[i, 2] = cost + survive
        else:
            penalty = -(weight * _squares(ctrl, i))
            reward[i, 0] = np.float32(np.float64(velocity) + penalty) + survive
            reward[i, 1] = np.float32(np.float64(height) + penalty) + survive
        done[i] = not healthy and terminate_when_unhealthy
        x_before[row] = x
        _observe(qpos, qvel, row, obs, i, 1, True)
        _finish(obs, reward, bad, i, _unstable(warnings, after_reset, row))
    return obs, reward, done, bad
