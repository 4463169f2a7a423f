"""What a study costs: measured throughput per core, scaled to the study's budget.

For every environment of the study file, one short job (a population of random policies for
two generations, one worker, the study's engine) measures environment steps per second on one
core and the mean episode length of random policies (timed the second time, as a study
worker process runs many jobs). The study's cost follows:

    steps of one job = (pop_size × (generations + 1) × episodes
                        + pop_size × held_out_episodes) × episode length
    core-hours       = Σ over jobs of steps / (steps per second per core) / 3600

shown twice: with the episode lengths of random policies (a floor, since hopper, walker2d and
humanoid episodes grow as policies learn to stay up) and with every episode at its time limit
(a ceiling). The held-out evaluation of the final set is counted as if the final set held
``pop_size`` policies. Wall time on N cores is core-hours / N, and never less than the longest
job.

    .venv/bin/python benchmarks/study_cost.py studies/paper.toml --cores 2 16 64 256
"""

from __future__ import annotations

import argparse
import os
import time

from omopso_rl.core.envs import episode_limit
from omopso_rl.run.runner import RunSpec, run
from omopso_rl.study import load_study


def measure(env_id: str, pop_size: int, engine: str, max_episode_steps: int | None) -> dict:
    spec = RunSpec(
        env_id=env_id,
        pop_size=pop_size,
        generations=1,
        episodes=1,
        algorithm="nsga2",
        engine=engine,
        workers=1,
        max_episode_steps=max_episode_steps,
        held_out_episodes=0,  # the probe times training evaluations only
    )
    run(spec)  # once untimed: the process's one-time costs (imports, compiled kernels, caches)
    start = time.perf_counter()
    record = run(spec)
    wall = time.perf_counter() - start
    steps = int(record.history["steps"][-1])
    episodes = int(record.history["episodes"][-1])
    return {"rate": steps / wall, "length": steps / episodes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="a study file, e.g. studies/paper.toml")
    parser.add_argument("--cores", type=int, nargs="+", default=[os.cpu_count() or 1, 64])
    parser.add_argument("--probe-pop-size", type=int, default=20)
    args = parser.parse_args()
    study = load_study(args.study)
    per_job = study.pop_size * (study.generations + 1) * study.episodes
    per_job += study.pop_size * study.held_out_episodes  # held-out, final set of ~pop_size
    jobs_per_env = len(study.algorithms) * study.trials
    print(
        f"{args.study}: {len(study.environments)} environments × {len(study.algorithms)} "
        f"algorithms × {study.trials} trials; {per_job:,} episodes per job; engine {study.engine}"
    )
    print(
        f"{'environment':20s} {'steps/s/core':>13s} {'random len':>11s} {'limit':>6s} "
        f"{'job h (random)':>15s} {'job h (limit)':>14s}"
    )
    totals = {"random": 0.0, "limit": 0.0}
    longest = {"random": 0.0, "limit": 0.0}
    for env_id in study.environments:
        figures = measure(env_id, args.probe_pop_size, study.engine, study.max_episode_steps)
        limit = episode_limit(env_id, study.max_episode_steps) or figures["length"]
        hours = {
            "random": per_job * figures["length"] / figures["rate"] / 3600,
            "limit": per_job * limit / figures["rate"] / 3600,
        }
        for key in totals:
            totals[key] += hours[key] * jobs_per_env
            longest[key] = max(longest[key], hours[key])
        print(
            f"{env_id:20s} {figures['rate']:13,.0f} {figures['length']:11.0f} {limit:6d} "
            f"{hours['random']:15.2f} {hours['limit']:14.2f}"
        )
    print()
    print(
        f"{'episode lengths':16s} {'core-hours':>11s} "
        + " ".join(f"{f'{n} cores (h)':>14s}" for n in args.cores)
    )
    for key, label in (("random", "random policies"), ("limit", "time limit")):
        walls = [max(totals[key] / n, longest[key]) for n in args.cores]
        print(f"{label:16s} {totals[key]:11.1f} " + " ".join(f"{w:14.1f}" for w in walls))


if __name__ == "__main__":
    main()
