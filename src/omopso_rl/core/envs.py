"""Building MO-Gymnasium environments and describing their objectives."""

from __future__ import annotations

import contextlib
import difflib
import importlib.util
import io
import warnings
from functools import lru_cache

import gymnasium as gym
import mo_gymnasium  # noqa: F401  (registers the MO-Gymnasium ids)
import mujoco
import numpy as np

from .errors import UserError
from .testproblems import TEST_PROBLEMS


def _ignore_mujoco_warning(message: str) -> None:
    """MuJoCo's warnings are counted in ``MjData.warning`` (which the engines read); without a
    handler MuJoCo also prints them and appends them to ``MUJOCO_LOG.TXT`` in the working
    directory, once per unstable step."""


if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_ignore_mujoco_warning)

# MO-Gymnasium gives no objective names; these follow each environment's docstring.
OBJECTIVE_NAMES: dict[str, tuple[str, ...]] = {
    "mo-reacher-v5": ("target_1", "target_2", "target_3", "target_4"),
    "mo-hopper-v5": ("forward", "jump", "energy"),
    "mo-hopper-2obj-v5": ("forward", "jump"),
    "mo-walker2d-v5": ("forward", "energy"),
    "mo-ant-v5": ("x_velocity", "y_velocity", "energy"),
    "mo-ant-2obj-v5": ("x_velocity", "y_velocity"),
    "mo-humanoid-v5": ("forward", "energy"),
    "mo-halfcheetah-v5": ("forward", "energy"),
    "mo-swimmer-v5": ("forward", "energy"),
    "mo-mountaincar-v0": ("time", "reverse", "forward"),
    "deep-sea-treasure-v0": ("treasure", "time"),
}

# The environments whose objectives carry MuJoCo's healthy reward ("alive bonus"), as
# MO-Gymnasium 1.3's v5 classes add it: id -> (its value per healthy step, the objectives
# that carry it). Hopper, Ant (info["reward_survive"]), Walker2d and Humanoid
# (self.healthy_reward) add it to every objective of their reward vector, so "stay upright"
# pays in every objective; Gymnasium's v5 pays it only while the body is healthy (1 per step,
# 5 for Humanoid). HalfCheetah, Swimmer and Reacher have none. The alive-bonus shift
# (``alive_shift``, docs/algorithm.md) applies to these objectives only.
HEALTHY_REWARD: dict[str, tuple[float, tuple[int, ...]]] = {
    "mo-hopper-v5": (1.0, (0, 1, 2)),
    "mo-hopper-2obj-v5": (1.0, (0, 1)),
    "mo-walker2d-v5": (1.0, (0, 1)),
    "mo-ant-v5": (1.0, (0, 1, 2)),
    "mo-ant-2obj-v5": (1.0, (0, 1)),
    "mo-humanoid-v5": (5.0, (0, 1)),
}


def healthy_objectives(env_id: str) -> tuple[int, ...]:
    """The objectives of ``env_id`` that carry a healthy reward (none: empty)."""
    return HEALTHY_REWARD.get(env_id, (0.0, ()))[1]


def check_alive_shift(env_id: str, shift: float) -> None:
    """A one-line UserError for a positive ``shift`` on an environment without a healthy
    reward."""
    if shift and not healthy_objectives(env_id):
        raise UserError(
            f"alive_shift {shift:g} on {env_id}, whose objectives carry no healthy reward; "
            f"it applies to {', '.join(HEALTHY_REWARD)}"
        )


# The seven MuJoCo environments of the paper's study.
PAPER_ENVIRONMENTS: tuple[str, ...] = (
    "mo-reacher-v5",
    "mo-hopper-v5",
    "mo-walker2d-v5",
    "mo-ant-v5",
    "mo-humanoid-v5",
    "mo-halfcheetah-v5",
    "mo-swimmer-v5",
)


# MO-Gymnasium's environments that need an optional package: the sub-package of
# ``mo_gymnasium.envs`` of their entry point -> (modules they import, MO-Gymnasium's extra).
OPTIONAL_PACKAGES: dict[str, tuple[tuple[str, ...], str]] = {
    "lunar_lander": (("Box2D",), "box2d"),
    "mario": (("nes_py", "gym_super_mario_bros"), "mario"),
    "highway": (("highway_env",), "highway"),
    "minecart": (("scipy",), "minecart"),
}


def missing_packages(env_id: str) -> tuple[list[str], str | None]:
    """The modules that the registered ``env_id`` needs and this machine lacks, and the
    MO-Gymnasium extra that installs them (``[], None`` when nothing is missing)."""
    if env_id not in gym.registry:
        return [], None
    entry_point = str(gym.registry[env_id].entry_point)
    parts = entry_point.split(":")[0].split(".")
    if parts[:2] != ["mo_gymnasium", "envs"] or len(parts) < 3:
        return [], None
    modules, extra = OPTIONAL_PACKAGES.get(parts[2], ((), None))
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    return missing, extra if missing else None


def install_hint(extra: str) -> str:
    return f"pip install 'mo-gymnasium[{extra}]'"


def suggest_env_ids(env_id: str, known: list[str] | None = None, n: int = 5) -> list[str]:
    """The ids closest to a mistyped ``env_id``, the closest first: by spelling (ignoring
    case), then those that share its name without the version (``mo-swimmer`` for any
    ``mo-swimmer-vN``). ``known``: the ids to choose from (default: every registered one and
    the test problems)."""
    if known is None:
        known = [*gym.registry, *TEST_PROBLEMS]
    by_lower = {k.lower(): k for k in known}
    typed = str(env_id).lower()
    close = [by_lower[k] for k in difflib.get_close_matches(typed, list(by_lower), n, 0.6)]
    stem = typed.split("-v")[0]
    close += [k for k in known if stem and stem in k.lower() and k not in close]
    return close[:n]


def check_env_id(env_id: str) -> None:
    """Raise a one-line UserError unless ``env_id`` is a registered MO-Gymnasium id whose
    optional packages are installed."""
    if env_id not in gym.registry:
        close = suggest_env_ids(env_id)
        hint = f" (did you mean: {', '.join(close)}?)" if close else ""
        raise UserError(f"unknown environment id {env_id!r}{hint}")
    missing, extra = missing_packages(env_id)
    if missing:
        assert extra is not None  # a missing module is one of OPTIONAL_PACKAGES, with its extra
        raise UserError(
            f"{env_id} needs {' and '.join(missing)}, not installed here: {install_hint(extra)}"
        )


def make_env(env_id: str, max_episode_steps: int | None = None, **kwargs) -> gym.Env:
    """A fresh environment, its time limit optionally capped at ``max_episode_steps``."""
    check_env_id(env_id)
    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        try:
            env = gym.make(env_id, disable_env_checker=True, **kwargs)
        except (ImportError, gym.error.DependencyNotInstalled) as error:
            # a package the table above does not know of (or a broken installation)
            reason = " ".join(str(error).split()) or type(error).__name__
            raise UserError(f"{env_id} needs a package that cannot be imported: {reason}") from None
        if max_episode_steps is not None:
            assert env.spec is not None  # gym.make gives every environment its spec
            limit = env.spec.max_episode_steps
            if limit is None or max_episode_steps < limit:
                env = gym.wrappers.TimeLimit(env.unwrapped, max_episode_steps)
    return env


def episode_limit(env_id: str, max_episode_steps: int | None = None) -> int | None:
    """The number of steps after which an episode is truncated (None: no limit)."""
    limit = gym.registry[env_id].max_episode_steps
    if max_episode_steps is None:
        return limit
    return max_episode_steps if limit is None else min(limit, max_episode_steps)


@lru_cache(maxsize=64)
def describe(env_id: str) -> tuple[gym.Space, gym.Space, int]:
    """Observation space, action space and number of objectives of ``env_id``."""
    env = make_env(env_id)
    try:
        reward_space = getattr(env.unwrapped, "reward_space", None)
        if reward_space is None:
            raise UserError(f"{env_id!r} is not a multi-objective environment (no reward_space)")
        n_objectives = int(np.prod(reward_space.shape))
        return env.observation_space, env.action_space, n_objectives
    finally:
        env.close()


def objective_names(env_id: str, n_objectives: int | None = None) -> list[str]:
    """Names of the objectives, from the table above or ``objective_<i>``."""
    if n_objectives is None:
        n_objectives = describe(env_id)[2]
    names = OBJECTIVE_NAMES.get(env_id)
    if names is None or len(names) != n_objectives:
        return [f"objective_{i}" for i in range(n_objectives)]
    return list(names)
