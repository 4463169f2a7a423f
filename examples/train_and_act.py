"""Train a small run from Python, follow it generation by generation, then act with its policies.

    python examples/train_and_act.py [OUT]

The run's held-out returns are replayed in a plain MO-Gymnasium environment: the same
episode seeds give the same returns, bit for bit.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import mo_gymnasium as mo_gym
import numpy as np

import omopso_rl


def main(out: Path) -> dict:
    rows: list[dict] = []
    omopso_rl.train(
        "mo-swimmer-v5",
        algorithm="omopso",
        pop_size=6,
        generations=3,
        episodes=1,
        max_episode_steps=50,
        held_out_episodes=2,
        seed=0,
        out=out / "swimmer",
        on_generation=rows.append,  # called at the end of every generation
        history=out / "swimmer-history.csv",  # history.csv as the run goes (tail -f)
    )
    print(f"{len(rows)} generations, {rows[-1]['evaluations']} evaluations")

    run = omopso_rl.load_run(out / "swimmer")
    env = mo_gym.make(run.env_id, max_episode_steps=run.settings.max_episode_steps)
    obs, _ = env.reset(seed=0)
    action = run[0](obs)  # a continuous policy is deterministic
    print("first action:", action)

    replayed = np.array(
        [np.mean([p.rollout(env, e) for e in run.held_out_episodes()], axis=0) for p in run]
    )
    print("held-out returns (held_out.csv):\n", run.held_out)
    print("replayed in mo_gymnasium.make(...):\n", replayed)
    return {"rows": rows, "run": run, "replayed": replayed, "action": action}


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as folder:
        main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(folder))
