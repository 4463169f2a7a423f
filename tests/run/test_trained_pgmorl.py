"""PGMORL's policies through the public API: a saved PGMORL policy (clip head, its own
observation normalisation, 64-64 network) replayed in ``mo_gymnasium.make(...)`` gives the run's
held-out returns for the same episode seeds."""

from __future__ import annotations

import mo_gymnasium as mo_gym
import numpy as np
import pytest

import omopso_rl

pytestmark = pytest.mark.morl  # needs the optional `morl` extra (torch, morl-baselines)

pytest.importorskip("torch")
pytest.importorskip("morl_baselines")

# a PGMORL run small enough for a test (tests/algorithms/test_pgmorl.py's settings)
OPTIONS = {
    "total_steps": 4000,
    "population": 4,
    "steps_per_iteration": 16,
    "warmup_iterations": 3,
    "evolutionary_iterations": 2,
    "generations": 1,
}


def test_a_pgmorl_policy_replays_its_held_out_returns(tmp_path):
    omopso_rl.train(
        "mo-swimmer-v5",
        algorithm="pgmorl",
        pop_size=10,
        generations=4,
        episodes=1,
        seed=3,
        max_episode_steps=20,
        held_out_episodes=2,
        options=OPTIONS,
        out=tmp_path / "pgmorl",
    )
    run = omopso_rl.load_run(tmp_path / "pgmorl")
    assert run.settings.policy.head == "clip" and run.settings.policy.obs_normalisation
    env = mo_gym.make(run.env_id, max_episode_steps=run.settings.max_episode_steps)
    for policy in run:
        replayed = np.mean([policy.rollout(env, e) for e in run.held_out_episodes()], axis=0)
        np.testing.assert_array_equal(replayed, policy.held_out_returns)
    np.testing.assert_array_equal(omopso_rl.evaluate_run(run), run.held_out)
