"""The reference engine: MO-Gymnasium's own ``env.step``, one policy and one step at a time."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..core.envs import make_env
from ..core.policies import PolicySpec
from ..core.seeding import action_generator, episode_reset_seed
from .contract import DIVERGED_RETURN, Evaluation, EvaluationSettings, states_of

# MuJoCo warnings that mean the simulation became unstable (it then resets itself silently).
_INSTABILITY_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")


def instability_count(env) -> int:
    """Number of MuJoCo instability warnings raised so far (0 for non-MuJoCo envs)."""
    data = getattr(env.unwrapped, "data", None)
    if data is None or not hasattr(data, "warning"):
        return 0
    return sum(
        int(data.warning[getattr(mujoco.mjtWarning, w)].number) for w in _INSTABILITY_WARNINGS
    )


def run_episode(
    env,
    spec: PolicySpec,
    layers,
    reset_seed: int,
    rng,
    gamma: float,
    normaliser=None,
    observe=None,
    states=None,
):
    """One episode: returns (vector return, steps, diverged).

    ``normaliser`` is the policy's observation normaliser (:meth:`PolicySpec.normaliser`).
    ``observe(step)``, if given, is called after the reset (step 0) and after each step that
    did not diverge, with the environment in that state (this is how videos are drawn).
    ``states``, if given (count, sum, sum of squares), adds each state the policy acts on.
    """
    obs, _ = env.reset(seed=reset_seed)
    warnings_before = instability_count(env)
    if observe is not None:
        observe(0)
    total = None
    discount, steps = 1.0, 0
    while True:
        if states is not None:
            state = np.ravel(np.asarray(obs, dtype=np.float64))
            states[0] += 1
            states[1] += state
            states[2] += state * state
        logits = spec.logits(layers, spec.normalise(np.ravel(obs), normaliser))
        actions = spec.actions(logits, rng.random() if spec.action_type == "discrete" else None)
        action = int(actions) if spec.action_type == "discrete" else actions
        obs, reward, terminated, truncated, _ = env.step(action)
        steps += 1
        reward = np.asarray(reward, dtype=np.float64)
        if total is None:
            total = np.zeros_like(reward)
        if (
            not np.all(np.isfinite(reward))
            or not np.all(np.isfinite(obs))
            or instability_count(env) > warnings_before
        ):
            return np.full_like(total, DIVERGED_RETURN), steps, True
        total += discount * reward
        discount *= gamma
        if observe is not None:
            observe(steps)
        if terminated or truncated:
            return total, steps, False


def evaluate(settings: EvaluationSettings, weights: np.ndarray, seed: int) -> Evaluation:
    """Evaluate each policy on ``settings.episodes`` seeded episodes, sequentially."""
    env = make_env(settings.env_id, settings.max_episode_steps)
    try:
        spec = settings.policy_spec(env.observation_space, env.action_space)
        # MO-Gymnasium's environments add reward_space to gymnasium's Env
        n_objectives = int(np.prod(env.unwrapped.reward_space.shape))  # type: ignore[attr-defined]
        shape = (len(weights), settings.episodes)
        returns = np.empty((*shape, n_objectives))
        lengths = np.zeros(shape, dtype=np.int64)
        bad_episodes = np.zeros(shape, dtype=bool)
        recorded = None
        if settings.records_states:
            recorded = (
                np.zeros(shape, dtype=np.int64),
                np.zeros((*shape, spec.obs_dim)),
                np.zeros((*shape, spec.obs_dim)),
            )
        steps = diverged = 0
        for i, theta in enumerate(weights):
            layers = spec.unflatten(theta)
            normaliser = spec.normaliser(theta)
            for j in range(settings.episodes):
                rng = action_generator(seed, j)
                states: list[Any] | None = None
                if recorded is not None:
                    states = [0, np.zeros(spec.obs_dim), np.zeros(spec.obs_dim)]
                ret, n, bad = run_episode(
                    env,
                    spec,
                    layers,
                    episode_reset_seed(seed, j),
                    rng,
                    settings.gamma,
                    normaliser,
                    states=states,
                )
                returns[i, j] = ret
                lengths[i, j] = n
                bad_episodes[i, j] = bad
                if recorded is not None and states is not None and not bad:
                    recorded[0][i, j] = int(states[0])
                    recorded[1][i, j] = states[1]
                    recorded[2][i, j] = states[2]
                steps += n
                diverged += bad
        return Evaluation(
            returns=returns,
            steps=steps,
            diverged=diverged,
            lengths=lengths,
            diverged_episodes=bad_episodes,
            **states_of(recorded),
        )
    finally:
        env.close()
