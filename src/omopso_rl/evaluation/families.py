"""The paper's seven MuJoCo environment families, vectorised over episodes.

Each family reproduces its MO-Gymnasium ``reset`` and ``step`` bit for bit: the reset noise
is drawn from gymnasium's ``np_random`` with the same calls in the same order, observations
and vector rewards use the same numpy expressions (the same float32 casts, the same
float64/float32 mixing in the in-place sums), and the healthy checks (terminations) are the
same comparisons. Parameters (cost weights, healthy ranges, reset noise, frame skip, model)
are read from a real environment object built with the registration's keyword arguments, so
ids registered with other kwargs are reproduced too; a configuration a family does not cover
(e.g. an observation flag switched off) makes :func:`family_of` return ``None``. Families
whose step reads only ``qpos`` and ``qvel`` also name a compiled :attr:`Family.kernel`
(:mod:`.kernels`) that the engine runs instead of their numpy methods on ``Batch``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from mo_gymnasium.envs.mujoco.ant_v5 import MOAntEnv
from mo_gymnasium.envs.mujoco.half_cheetah_v5 import MOHalfCheehtahEnv
from mo_gymnasium.envs.mujoco.hopper_v5 import MOHopperEnv
from mo_gymnasium.envs.mujoco.humanoid_v5 import MOHumanoidEnv
from mo_gymnasium.envs.mujoco.reacher_v5 import MOReacherEnv
from mo_gymnasium.envs.mujoco.swimmer_v5 import MOSwimmerEnv
from mo_gymnasium.envs.mujoco.walker2d_v5 import MOWalker2dEnv

from . import kernels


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


class Upright(Family):
    """A planar walker healthy while its height and angle (``qpos[1]``, ``qpos[2]``) lie in
    the environment's ranges; it observes ``qpos[1:]`` and the clipped ``qvel``."""

    def observe(self, f):
        return np.concatenate([f["qpos"][:, 1:], np.clip(f["qvel"], -10, 10)], axis=1)

    def upright(self, qpos: np.ndarray) -> np.ndarray:
        """The rows whose height and angle lie in their ranges."""
        min_z, max_z, min_angle, max_angle = self.upright_parameters()
        z, angle = qpos[:, 1], qpos[:, 2]
        return (min_z < z) & (z < max_z) & (min_angle < angle) & (angle < max_angle)

    def upright_parameters(self) -> tuple[float, float, float, float]:
        """The kernels' ``min_z, max_z, min_angle, max_angle``."""
        (min_z, max_z), (min_angle, max_angle) = (
            self.env._healthy_z_range,
            self.env._healthy_angle_range,
        )
        return float(min_z), float(max_z), float(min_angle), float(max_angle)


class Hopper(Upright):
    """mo-hopper-v5 (and its 2-objective variant)."""

    def healthy(self, f):
        qpos = f["qpos"]
        state = np.concatenate([qpos, f["qvel"]], axis=1)[:, 2:]
        min_state, max_state = self.env._healthy_state_range
        return np.all((min_state < state) & (state < max_state), axis=1) & self.upright(qpos)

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
        min_state, max_state = env._healthy_state_range
        return (
            float(self.dt),
            float(env._ctrl_cost_weight),
            float(self.init_qpos[1]),
            float(min_state),
            float(max_state),
            *self.upright_parameters(),
            float(env._healthy_reward),
            bool(env._terminate_when_unhealthy),
            bool(env._cost_objective),
        )


class Walker2d(Upright):
    """mo-walker2d-v5."""

    def reward(self, f, before, actions):
        env, qpos = self.env, f["qpos"]
        x_velocity = (qpos[:, 0] - before) / self.dt
        healthy = self.upright(qpos)
        vec = np.stack([x_velocity, self.control_cost_ratio(actions)], axis=1).astype(np.float32)
        vec += (healthy * env._healthy_reward)[:, None]
        return vec, ~healthy & env._terminate_when_unhealthy

    kernel = staticmethod(kernels.walker2d)

    def kernel_parameters(self):
        env = self.env
        return (
            float(self.dt),
            float(env._ctrl_cost_weight),
            *self.upright_parameters(),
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


# MO-Gymnasium's environment class -> the family that reproduces it
FAMILIES: dict[type, type[Family]] = {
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
    family = FAMILIES.get(type(env))
    if family is None or not family.supports(env):
        return None
    return family(env)
