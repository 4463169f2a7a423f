"""The paper's seven MuJoCo environments, stepped directly in MuJoCo, many episodes at once.

Each environment family below reproduces its MO-Gymnasium ``step`` and ``reset`` bit for bit:
the reset noise is drawn from gymnasium's ``np_random`` with the same calls in the same
order, observations and vector rewards use the same numpy expressions (the same float32
casts, the same float64/float32 mixing in the in-place sums), and the healthy checks are
the same comparisons. Parameters (cost weights, healthy ranges, reset noise, frame skip,
model) are read from a real environment object built with the registration's keyword
arguments, so ids registered with other kwargs are reproduced too; a configuration a
family does not cover (e.g. an observation flag switched off) makes :func:`direct_family`
return ``None`` and the engine falls back to stepping real environment objects. Families
on ``Batch`` whose step reads only ``qpos`` and ``qvel`` also name a compiled
:attr:`Family.kernel` (:mod:`.kernels`) that the engine runs instead of their numpy methods.

Two physics backends advance the episodes in lockstep:

- :class:`BatchPhysics`, ``mujoco.batch.Batch``: one C++ call steps every live episode for
  ``frame_skip`` substeps on ``workers`` threads (bit-identical to one ``MjData`` per
  episode at any thread count);
- :class:`ThreadedPhysics`, for observations that need ``mj_rnePostConstraint``
  (``cfrc_ext`` of Ant and Humanoid), which ``Batch`` does not compute: per-thread
  ``MjData`` scratch objects loaded from and saved to ``mjSTATE_INTEGRATION`` rows, stepped
  from Python threads (``mj_step`` releases the GIL, nothing else here does).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import mujoco
import mujoco.batch
import numpy as np
from gymnasium.utils import seeding

from . import diverged, kernels

_WARNING_IDS = list(kernels.INSTABILITY_WARNINGS)
# the same counters as a slice where they are adjacent (cheaper per episode)
_WARNINGS = (
    slice(_WARNING_IDS[0], _WARNING_IDS[-1] + 1)
    if _WARNING_IDS == list(range(_WARNING_IDS[0], _WARNING_IDS[-1] + 1))
    else _WARNING_IDS
)


def _holding_the_gil(name: str):
    """MuJoCo's C function ``name`` called without releasing the GIL, or the binding's.

    The bindings release the GIL around every call; for a call of a microsecond on a worker
    thread, winning it back from the other workers costs far more than the call (the
    environment's ``mj_rnePostConstraint`` after each step).
    """
    binding = getattr(mujoco, name)
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not (hasattr(mujoco.MjModel, "_address") and hasattr(mujoco.MjData, "_address")):
        return binding
    try:
        function = getattr(ctypes.PyDLL(path), name)
    except (OSError, AttributeError):  # another platform's library name, or another MuJoCo
        return binding
    function.argtypes, function.restype = (ctypes.c_void_p, ctypes.c_void_p), None
    return lambda model, data: function(model._address, data._address)


_rne_post_constraint = _holding_the_gil("mj_rnePostConstraint")
_STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)


def _ids32(ids: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(ids, dtype=np.int32)


class BatchPhysics:
    """Episodes as simulations of one ``mujoco.batch.Batch``; fields as live (nsim, ...) arrays."""

    def __init__(self, model: mujoco.MjModel, nsim: int, workers: int, fields: tuple[str, ...]):
        self.batch = mujoco.batch.Batch(model, nsim, nthread=workers)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.field = {name: self.batch.bind(name) for name in fields}
        self.field["qpos"], self.field["qvel"] = self.qpos, self.qvel
        self.warning = self.batch.warning  # (nsim, mjNWARNING, 2): mjWarningStat's fields
        self._number = self.warning[:, :, 1]  # (lastinfo, number): the counters
        self.after_reset = np.zeros(nsim, dtype=np.int64)
        core = getattr(self.batch, "_b", None)  # the C++ batch behind mujoco.batch.Batch
        self._step = getattr(core, "step", None) if hasattr(self.batch, "_check") else None

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """``mj_resetData``, then ``set_state(qpos, qvel)`` (which ends with ``mj_forward``)."""
        ids = _ids32(ids)
        self.batch.reset(ids, stage=_STAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids)
        self.after_reset[ids] = self._warning_count(ids)

    def kernel_inputs(self) -> tuple:
        """What every kernel of :mod:`.kernels` reads first: state views, warning counters,
        and the counters' values after each simulation's reset."""
        return self.qpos, self.qvel, self.warning, self.after_reset

    def advance(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> None:
        """Apply ``ctrl`` for ``nstep`` substeps (``ids``: sorted unique int32)."""
        self.ctrl[ids] = ctrl
        if self._step is None:
            self.batch.step(ids, nstep=nstep)
        # Batch.step's argument checks cost as much as a few episodes' physics at a few
        # live episodes; the ids here are valid by construction, failures are still raised
        elif failures := self._step(ids, nstep, _STAGE_NONE):
            self.batch._check(ids, failures)

    def step(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> np.ndarray:
        """Apply ``ctrl`` for ``nstep`` substeps; True where the simulation became unstable."""
        ids = _ids32(ids)
        self.advance(ids, ctrl, nstep)
        # as the reference: any instability warning since the reset
        return self._warning_count(ids) > self.after_reset[ids]

    def _warning_count(self, ids: np.ndarray) -> np.ndarray:
        return self._number[ids][:, _WARNING_IDS].sum(axis=1)


class ThreadedPhysics:
    """Episodes as ``mjSTATE_INTEGRATION`` rows, stepped on per-thread ``MjData`` objects.

    After each step it calls ``mj_rnePostConstraint``, as MuJoCo environments do, so that
    ``cfrc_ext`` is that of the environment; the fields named are copied out per episode.
    """

    _STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)

    def __init__(self, model: mujoco.MjModel, nsim: int, workers: int, fields: tuple[str, ...]):
        self.model = model
        self.state = np.zeros((nsim, mujoco.mj_stateSize(model, self._STATE)))
        self.datas = [mujoco.MjData(model) for _ in range(workers)]
        names = ("qpos", "qvel", *[f for f in fields if f not in ("qpos", "qvel")])
        template = self.datas[0]
        self.field = {name: np.zeros((nsim, *getattr(template, name).shape)) for name in names}
        self.qpos, self.qvel = self.field["qpos"], self.field["qvel"]
        # each scratch object's views of those fields, made once
        self._views = {id(d): [(self.field[n], getattr(d, n)) for n in names] for d in self.datas}
        self._unstable = np.zeros(nsim, dtype=bool)
        self._pool = ThreadPoolExecutor(workers - 1) if workers > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()

    def _save(self, data: mujoco.MjData, k: int) -> None:
        mujoco.mj_getState(self.model, data, self.state[k], self._STATE)
        for rows, view in self._views[id(data)]:
            rows[k] = view

    def _reset_some(self, data, work, ids, qpos, qvel) -> None:
        for i in work:
            mujoco.mj_resetData(self.model, data)
            data.qpos[:] = qpos[i]
            data.qvel[:] = qvel[i]
            mujoco.mj_forward(self.model, data)
            self._save(data, ids[i])

    def _step_some(self, data, work, ids, ctrl, nstep) -> None:
        model, number = self.model, data.warning.number
        for i in work:
            k = ids[i]
            mujoco.mj_setState(model, data, self.state[k], self._STATE)
            data.ctrl[:] = ctrl[i]
            # the counters are the scratch object's, not the episode's: count from zero
            number[_WARNINGS] = 0
            mujoco.mj_step(model, data, nstep=nstep)  # the only call that lets the GIL go
            _rne_post_constraint(model, data)
            self._unstable[k] = number[_WARNINGS].any()
            self._save(data, k)

    def _map(self, fn, ids, *arrays) -> None:
        """``fn`` over the episodes ``ids`` on every thread; each thread takes the next
        episode when it is free (the shared iterator), so uneven episodes balance out."""
        work, ids, pool = iter(range(len(ids))), ids.tolist(), self._pool
        # no pool: a single scratch object, the caller's thread does all the work
        futures = (
            []
            if pool is None
            else [pool.submit(fn, data, work, ids, *arrays) for data in self.datas[1:]]
        )
        fn(self.datas[0], work, ids, *arrays)
        for future in futures:
            future.result()

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self._map(self._reset_some, ids, qpos, qvel)

    def step(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> np.ndarray:
        self._map(lambda d, w, i, c: self._step_some(d, w, i, c, nstep), ids, ctrl)
        return self._unstable[ids]


class Family:
    """What one environment class computes, vectorised over episodes (rows of the fields)."""

    fields: tuple[str, ...] = ()  # derived MjData fields the observation or reward reads
    needs_contact_forces = False
    # the compiled step of :mod:`.kernels` (state-only families on BatchPhysics), or None
    kernel: Callable[..., tuple] | None = None

    def __init__(self, env) -> None:
        self.env = env
        self.model = env.model
        self.frame_skip = int(env.frame_skip)
        self.dt = env.dt
        self.init_qpos = env.init_qpos.copy()
        self.init_qvel = env.init_qvel.copy()
        self.n_objectives = int(np.prod(env.reward_space.shape))

    @classmethod
    def supports(cls, env) -> bool:
        return getattr(env, "_exclude_current_positions_from_observation", True) is True

    def reset_state(self, np_random: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``reset_model``'s qpos and qvel (uniform noise on both, as most families do)."""
        scale = self.env._reset_noise_scale
        qpos = self.init_qpos + np_random.uniform(low=-scale, high=scale, size=self.model.nq)
        qvel = self.init_qvel + np_random.uniform(low=-scale, high=scale, size=self.model.nv)
        return qpos, qvel

    def controls(self, actions: np.ndarray) -> np.ndarray:
        return actions

    def before_step(self, f: dict) -> np.ndarray:
        """What ``step`` reads before simulating (positions for the velocity rewards)."""
        return f["qpos"][:, 0].copy()

    def observe(self, f: dict) -> np.ndarray:
        raise NotImplementedError

    def reward(self, f: dict, before, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(float32 vector rewards, terminated) after a step."""
        raise NotImplementedError

    def control_cost_ratio(self, actions: np.ndarray) -> np.ndarray:
        """``info["reward_ctrl"] / ctrl_cost_weight``, in the environment's operation order."""
        weight = self.env._ctrl_cost_weight
        return -(weight * np.sum(np.square(actions), axis=-1)) / weight

    def kernel_parameters(self) -> tuple:
        """The arguments of :attr:`kernel` after its common ones."""
        raise NotImplementedError


def _weak(values: np.ndarray) -> np.ndarray:
    """A Python-float addend: numpy casts it to float32 before a float32 in-place sum."""
    return values.astype(np.float32)


class Reacher(Family):
    """mo-reacher-v5: Discrete(9) torques; rewards from the fingertip before the step."""

    fields = ("xpos",)

    def __init__(self, env) -> None:
        super().__init__(env)
        self.goal = env.goal.copy()
        self.action_table = np.array([env.action_dict[a] for a in range(len(env.action_dict))])
        self.fingertip = self.model.body("fingertip").id
        self.targets = [self.model.body(f"target{i}").id for i in range(1, 5)]

    @classmethod
    def supports(cls, env) -> bool:
        return True

    def reset_state(self, np_random):
        qpos = np_random.uniform(low=-0.1, high=0.1, size=self.model.nq) + self.init_qpos
        qpos[:2] = np.array([0, 3.1415 / 2])
        qpos[-len(self.goal) :] = self.goal
        qvel = self.init_qvel + np_random.uniform(low=-0.005, high=0.005, size=self.model.nv)
        qvel[-len(self.goal) :] = 0
        return qpos, qvel

    def controls(self, actions):
        return self.action_table[actions.astype(np.intp)]

    def before_step(self, f):
        xpos = f["xpos"]
        tip = xpos[:, self.fingertip, :2]
        # np.linalg.norm of a 2-vector is sqrt(x.dot(x)); a stacked matmul makes the same dot.
        distance = np.stack([tip - xpos[:, t, :2] for t in self.targets], axis=1)
        norms = np.sqrt(np.matmul(distance[..., None, :], distance[..., :, None])[..., 0, 0])
        return (1 - 4 * norms).astype(np.float32)

    def observe(self, f):
        theta = f["qpos"][:, :2]
        return np.concatenate([np.cos(theta), np.sin(theta), f["qvel"][:, :2] * 0.1], axis=1)

    def reward(self, f, before, actions):
        return before, np.zeros(len(before), dtype=bool)


class Hopper(Family):
    """mo-hopper-v5 (and its 2-objective variant)."""

    def observe(self, f):
        return np.concatenate([f["qpos"][:, 1:], np.clip(f["qvel"], -10, 10)], axis=1)

    def healthy(self, f):
        env, qpos = self.env, f["qpos"]
        state = np.concatenate([qpos, f["qvel"]], axis=1)[:, 2:]
        (min_state, max_state), (min_z, max_z) = env._healthy_state_range, env._healthy_z_range
        min_angle, max_angle = env._healthy_angle_range
        z, angle = qpos[:, 1], qpos[:, 2]
        return (
            np.all((min_state < state) & (state < max_state), axis=1)
            & (min_z < z)
            & (z < max_z)
            & (min_angle < angle)
            & (angle < max_angle)
        )

    def reward(self, f, before, actions):
        env, qpos = self.env, f["qpos"]
        x_velocity = (qpos[:, 0] - before) / self.dt
        height = 10 * (qpos[:, 1] - self.init_qpos[1])
        healthy = self.healthy(f)
        # is_healthy is a Python bool here, so the healthy reward is a Python float
        survive = _weak(healthy * env._healthy_reward)
        if env._cost_objective:
            vec = np.stack([x_velocity, height, self.control_cost_ratio(actions)], axis=1)
            vec = vec.astype(np.float32)
        else:
            vec = np.stack([x_velocity, height], axis=1).astype(np.float32)
            weight = env._ctrl_cost_weight
            vec += (-(weight * np.sum(np.square(actions), axis=-1)))[:, None]
        vec += survive[:, None]
        return vec, ~healthy & env._terminate_when_unhealthy

    kernel = staticmethod(kernels.hopper)

    def kernel_parameters(self):
        env = self.env
        (min_state, max_state), (min_z, max_z) = env._healthy_state_range, env._healthy_z_range
        min_angle, max_angle = env._healthy_angle_range
        return (
            float(self.dt),
            float(env._ctrl_cost_weight),
            float(self.init_qpos[1]),
            float(min_state),
            float(max_state),
            float(min_z),
            float(max_z),
            float(min_angle),
            float(max_angle),
            float(env._healthy_reward),
            bool(env._terminate_when_unhealthy),
            bool(env._cost_objective),
        )


class Walker2d(Family):
    """mo-walker2d-v5."""

    def observe(self, f):
        return np.concatenate([f["qpos"][:, 1:], np.clip(f["qvel"], -10, 10)], axis=1)

    def reward(self, f, before, actions):
        env, qpos = self.env, f["qpos"]
        x_velocity = (qpos[:, 0] - before) / self.dt
        (min_z, max_z), (min_angle, max_angle) = env._healthy_z_range, env._healthy_angle_range
        z, angle = qpos[:, 1], qpos[:, 2]
        healthy = (min_z < z) & (z < max_z) & (min_angle < angle) & (angle < max_angle)
        vec = np.stack([x_velocity, self.control_cost_ratio(actions)], axis=1).astype(np.float32)
        vec += (healthy * env._healthy_reward)[:, None]
        return vec, ~healthy & env._terminate_when_unhealthy

    kernel = staticmethod(kernels.walker2d)

    def kernel_parameters(self):
        env = self.env
        (min_z, max_z), (min_angle, max_angle) = env._healthy_z_range, env._healthy_angle_range
        return (
            float(self.dt),
            float(env._ctrl_cost_weight),
            float(min_z),
            float(max_z),
            float(min_angle),
            float(max_angle),
            float(env._healthy_reward),
            bool(env._terminate_when_unhealthy),
        )


class ForwardAndEnergy(Family):
    """Families rewarded with [x velocity, -control cost], without termination; their
    observation is ``qpos[skip:]`` and ``qvel``."""

    skip = 1

    def observe(self, f):
        return np.concatenate([f["qpos"][:, self.skip :], f["qvel"]], axis=1)

    def reward(self, f, before, actions):
        x_velocity = (f["qpos"][:, 0] - before) / self.dt
        vec = np.stack([x_velocity, self.control_cost_ratio(actions)], axis=1).astype(np.float32)
        return vec, np.zeros(len(vec), dtype=bool)

    kernel = staticmethod(kernels.forward_and_energy)

    def kernel_parameters(self):
        return (float(self.dt), float(self.env._ctrl_cost_weight), self.skip)


class HalfCheetah(ForwardAndEnergy):
    """mo-halfcheetah-v5: no termination."""

    def reset_state(self, np_random):
        scale = self.env._reset_noise_scale
        qpos = self.init_qpos + np_random.uniform(low=-scale, high=scale, size=self.model.nq)
        qvel = self.init_qvel + scale * np_random.standard_normal(self.model.nv)
        return qpos, qvel


class Swimmer(ForwardAndEnergy):
    """mo-swimmer-v5: no termination."""

    skip = 2


class Ant(Family):
    """mo-ant-v5 (and its 2-objective variant): contact forces in observation and reward."""

    fields = ("xpos", "cfrc_ext")
    needs_contact_forces = True

    def __init__(self, env) -> None:
        super().__init__(env)
        self.main_body = self.model.body(env._main_body).id

    @classmethod
    def supports(cls, env) -> bool:
        return super().supports(env) and env._include_cfrc_ext_in_observation is True

    reset_state = HalfCheetah.reset_state

    def before_step(self, f):
        return f["xpos"][:, self.main_body, :2].copy()

    def contact_forces(self, f):
        low, high = self.env._contact_force_range
        return np.clip(f["cfrc_ext"], low, high)

    def observe(self, f):
        n = len(f["qpos"])
        contact = self.contact_forces(f)[:, 1:].reshape(n, -1)
        return np.concatenate([f["qpos"][:, 2:], f["qvel"], contact], axis=1)

    def reward(self, f, before, actions):
        env, qpos = self.env, f["qpos"]
        velocity = (f["xpos"][:, self.main_body, :2] - before) / self.dt
        state = np.concatenate([qpos, f["qvel"]], axis=1)
        min_z, max_z = env._healthy_z_range
        healthy = np.isfinite(state).all(axis=1) & (min_z <= qpos[:, 2]) & (qpos[:, 2] <= max_z)
        contact_cost = env._contact_cost_weight * np.sum(
            np.square(self.contact_forces(f)), axis=(1, 2)
        )
        if env._cost_objective:
            vec = np.stack([velocity[:, 0], velocity[:, 1], self.control_cost_ratio(actions)], 1)
            vec = vec.astype(np.float32)
        else:
            vec = velocity.astype(np.float32)
            weight = env._ctrl_cost_weight
            vec += (-(weight * np.sum(np.square(actions), axis=-1)))[:, None]
        vec += (healthy * env._healthy_reward)[:, None]
        vec += (-contact_cost)[:, None]
        return vec, ~healthy & env._terminate_when_unhealthy


class Humanoid(Family):
    """mo-humanoid-v5: inertias, velocities, actuator and contact forces in the observation."""

    fields = ("xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")
    needs_contact_forces = True

    @classmethod
    def supports(cls, env) -> bool:
        flags = (
            "_include_cinert_in_observation",
            "_include_cvel_in_observation",
            "_include_qfrc_actuator_in_observation",
            "_include_cfrc_ext_in_observation",
        )
        return super().supports(env) and all(getattr(env, f) is True for f in flags)

    def mass_center(self, f):
        # the environment's einsum over bodies, with an episode axis (same summation order)
        mass = self.model.body_mass
        return (np.einsum("b,nbj->nj", mass, f["xipos"]) / mass.sum())[:, 0:2]

    def before_step(self, f):
        return self.mass_center(f)

    def observe(self, f):
        n = len(f["qpos"])
        return np.concatenate(
            [
                f["qpos"][:, 2:],
                f["qvel"],
                f["cinert"][:, 1:].reshape(n, -1),
                f["cvel"][:, 1:].reshape(n, -1),
                f["qfrc_actuator"][:, 6:],
                f["cfrc_ext"][:, 1:].reshape(n, -1),
            ],
            axis=1,
        )

    def reward(self, f, before, actions):
        env, qpos = self.env, f["qpos"]
        velocity = (self.mass_center(f) - before) / self.dt
        min_z, max_z = env._healthy_z_range
        healthy = (min_z < qpos[:, 2]) & (qpos[:, 2] < max_z)
        min_cost, max_cost = env._contact_cost_range
        contact_cost = np.clip(
            env._contact_cost_weight * np.sum(np.square(f["cfrc_ext"]), axis=(1, 2)),
            min_cost,
            max_cost,
        )
        vec = np.stack([velocity[:, 0], self.control_cost_ratio(actions)], axis=1)
        vec = vec.astype(np.float32)
        vec += (healthy * env._healthy_reward)[:, None]
        vec += (-contact_cost)[:, None]
        return vec, ~healthy & env._terminate_when_unhealthy


def _families() -> dict[type, type[Family]]:
    from mo_gymnasium.envs.mujoco.ant_v5 import MOAntEnv
    from mo_gymnasium.envs.mujoco.half_cheetah_v5 import MOHalfCheehtahEnv
    from mo_gymnasium.envs.mujoco.hopper_v5 import MOHopperEnv
    from mo_gymnasium.envs.mujoco.humanoid_v5 import MOHumanoidEnv
    from mo_gymnasium.envs.mujoco.reacher_v5 import MOReacherEnv
    from mo_gymnasium.envs.mujoco.swimmer_v5 import MOSwimmerEnv
    from mo_gymnasium.envs.mujoco.walker2d_v5 import MOWalker2dEnv

    return {
        MOReacherEnv: Reacher,
        MOHopperEnv: Hopper,
        MOWalker2dEnv: Walker2d,
        MOAntEnv: Ant,
        MOHumanoidEnv: Humanoid,
        MOHalfCheehtahEnv: HalfCheetah,
        MOSwimmerEnv: Swimmer,
    }


def family_of(env) -> Family | None:
    """The direct family reproducing ``env`` (an unwrapped environment), or None."""
    family = _families().get(type(env))
    if family is None or not family.supports(env):
        return None
    return family(env)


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
            rows, physics = _ids32(ids), self.physics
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
    from ..envs import make_env

    env = make_env(env_id)
    family = family_of(env.unwrapped)
    if family is None:
        env.close()
    return family
