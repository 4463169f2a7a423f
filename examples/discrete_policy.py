"""A discrete policy: sampled actions, the greedy action, and the engine's episodes replayed.

python examples/discrete_policy.py [OUT]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import mo_gymnasium as mo_gym
import numpy as np

import omopso_rl


def main(out: Path) -> dict:
    omopso_rl.train(
        "mo-mountaincar-v0",
        pop_size=6,
        generations=2,
        episodes=1,
        max_episode_steps=40,
        held_out_episodes=2,
        seed=0,
        out=out / "mountaincar",
    )
    run = omopso_rl.load_run(out / "mountaincar")
    policy = run[0]
    env = mo_gym.make(run.env_id, max_episode_steps=run.settings.max_episode_steps)
    obs, _ = env.reset(seed=0)
    print("probabilities:", policy.probabilities(obs))
    print(
        "sampled:", policy(obs, rng=np.random.default_rng(0)), "greedy:", policy(obs, greedy=True)
    )
    greedy = policy.rollout(env, 0, greedy=True)  # a plain reset seed, greedy actions
    print("greedy episode's return:", greedy)
    # the engine's held-out episodes: its reset seeds and its action draws
    replayed = np.mean([policy.rollout(env, e) for e in run.held_out_episodes()], axis=0)
    print("held-out:", policy.held_out_returns, "replayed:", replayed)
    return {"run": run, "replayed": replayed, "greedy": greedy}


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as folder:
        main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(folder))
