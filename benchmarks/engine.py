"""Steps per second of the evaluation engines against the physics limit.

For each environment, a population of random policies (weights uniform in [-1, 1], a
4-4-4 network) is evaluated over seeded episodes

(a) by the reference loop (``engine="gym"``: MO-Gymnasium's ``env.step``, one policy and one
    step at a time), timing every ``mj_step`` call it makes (and ``mj_rnePostConstraint``
    where the observation needs contact forces);
(b) by the fast engine, with one worker per core, in a fresh process whose peak resident
    memory is read afterwards;
(c) the physics limit: the steps of (a) divided by its time inside those MuJoCo calls
    spread over all cores.

Both engines run the same episodes (their returns are checked equal). Usage::

    python benchmarks/engine.py [--envs mo-hopper-v5 ...] [--policies 20] [--episodes 5]
    python benchmarks/engine.py --memory        # humanoid, 200 policies x 5 episodes
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import subprocess
import time

import numpy as np

from omopso_rl.core.envs import PAPER_ENVIRONMENTS, describe
from omopso_rl.core.policies import PolicySpec
from omopso_rl.evaluation import EvaluationSettings, evaluate

# Extra repeats for quick environments: until the reference loop ran this long in all.
MIN_SECONDS, MAX_REPEATS = 5.0, 12

# Environments whose observation holds cfrc_ext, so the limit counts mj_rnePostConstraint.
CONTACT_FORCE_OBSERVATIONS = ("mo-ant-v5", "mo-humanoid-v5")


def random_population(env_id: str, policies: int, seed: int = 0) -> np.ndarray:
    observation_space, action_space, _ = describe(env_id)
    spec = PolicySpec.from_spaces(observation_space, action_space, (4, 4, 4))
    return np.random.default_rng(seed).uniform(-1, 1, (policies, spec.n_weights))


class TimedMujoco:
    """Stands in for the ``mujoco`` module inside gymnasium, timing the physics calls."""

    def __init__(self, module, contact_forces: bool) -> None:
        self._module = module
        self._timed = {"mj_step"} | ({"mj_rnePostConstraint"} if contact_forces else set())
        self.seconds = 0.0

    def __getattr__(self, name):
        function = getattr(self._module, name)
        if name not in self._timed:
            return function

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        return timed


def reference_run(env_id: str, weights: np.ndarray, episodes: int, seed: int, cap):
    """(evaluation, wall seconds, seconds inside the physics calls) of the reference loop."""
    import mujoco
    from gymnasium.envs.mujoco import mujoco_env

    timer = TimedMujoco(mujoco, env_id in CONTACT_FORCE_OBSERVATIONS)
    mujoco_env.mujoco = timer
    try:
        settings = EvaluationSettings(
            env_id, episodes=episodes, engine="gym", max_episode_steps=cap
        )
        start = time.perf_counter()
        evaluation = evaluate(settings, weights, seed)
        wall = time.perf_counter() - start
    finally:
        mujoco_env.mujoco = mujoco
    return evaluation, wall, timer.seconds


def _peak_rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _engine_job(env_id, weights, episodes, seed, cap, workers, queue) -> None:
    settings = EvaluationSettings(
        env_id, episodes=episodes, engine="fast", workers=workers, max_episode_steps=cap
    )
    evaluate(settings, weights[:1], seed + 1)  # imports and first-call costs, not timed
    start = time.perf_counter()
    evaluation = evaluate(settings, weights, seed)
    wall = time.perf_counter() - start
    queue.put((evaluation.returns, evaluation.steps, wall, _peak_rss_mib()))


def engine_run(env_id, weights, episodes, seed, cap, workers):
    """(returns, steps, wall seconds, peak RSS in MiB) of the fast engine in a fresh process."""
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    process = context.Process(
        target=_engine_job, args=(env_id, weights, episodes, seed, cap, workers, queue)
    )
    process.start()
    result = queue.get()
    process.join()
    return result


def _share_job(env_id, weights, episodes, seed, cap, barrier, queue, index) -> None:
    settings = EvaluationSettings(
        env_id, episodes=episodes, engine="fast", workers=1, max_episode_steps=cap
    )
    evaluate(settings, weights[:1], seed + 1)
    barrier.wait()
    start = time.monotonic()
    evaluation = evaluate(settings, weights, seed)
    queue.put((index, evaluation.returns, evaluation.steps, start, time.monotonic()))


def processes_run(env_id, weights, episodes, seed, cap, processes):
    """The alternative to threads: ``processes`` engine processes (one worker each), each
    evaluating its share of the policies; (returns, steps, wall seconds from the common start
    to the last finish)."""
    context = multiprocessing.get_context("spawn")
    queue, barrier = context.Queue(), context.Barrier(processes)
    shares = np.array_split(np.arange(len(weights)), processes)
    jobs = [
        context.Process(
            target=_share_job,
            args=(env_id, weights[share], episodes, seed, cap, barrier, queue, i),
        )
        for i, share in enumerate(shares)
    ]
    for job in jobs:
        job.start()
    results = sorted(queue.get() for _ in jobs)
    for job in jobs:
        job.join()
    returns = np.concatenate([r[1] for r in results])
    wall = max(r[4] for r in results) - min(r[3] for r in results)
    return returns, sum(r[2] for r in results), wall


def load_average() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def speed_table(args) -> None:
    cores = os.cpu_count() or 1
    workers = args.workers or cores
    print(f"machine: {cpu_model()}, {cores} cores; engine workers: {workers}")
    print(f"{args.policies} policies x {args.episodes} episodes, 4-4-4 tanh, weights U[-1, 1]")
    print(f"best of at least {args.repeats} repeats (quick environments more)")
    print(f"load average before: {load_average()}")
    header = (
        f"{'environment':<18} {'steps':>7} {'reference':>10} {'engine':>10} {'limit':>10} "
        f"{'eng/ref':>8} {'eng/limit':>9} {'peak MiB':>9}  {'same':<5} {'repeats':>7}"
    )
    if args.processes:
        header += f"  {'processes':>10} {'proc/limit':>10}"
    print(header)
    for env_id in args.envs:
        weights = random_population(env_id, args.policies, args.seed)
        cap = args.max_episode_steps
        # best of --repeats for every timing (the machine is shared and noisy), more repeats
        # for environments whose episodes end quickly, until the reference ran MIN_SECONDS
        ref_wall = physics = wall = p_wall = float("inf")
        peak, spent, repeats = 0.0, 0.0, 0
        while repeats < args.repeats or (spent < MIN_SECONDS and repeats < MAX_REPEATS):
            repeats += 1
            reference, ref_seconds, physics_seconds = reference_run(
                env_id, weights, args.episodes, args.seed, cap
            )
            ref_wall, physics = min(ref_wall, ref_seconds), min(physics, physics_seconds)
            spent += ref_seconds
            returns, steps, seconds, rss = engine_run(
                env_id, weights, args.episodes, args.seed, cap, workers
            )
            wall, peak = min(wall, seconds), max(peak, rss)
            same = steps == reference.steps and np.allclose(
                returns, reference.returns, rtol=1e-6, atol=0
            )
            if args.processes:
                p_returns, p_steps, p_seconds = processes_run(
                    env_id, weights, args.episodes, args.seed, cap, workers
                )
                assert np.allclose(p_returns, reference.returns, rtol=1e-6, atol=0)
                p_wall = min(p_wall, p_seconds)
        limit = reference.steps / (physics / cores)
        ref_rate, rate = reference.steps / ref_wall, steps / wall
        line = (
            f"{env_id:<18} {steps:>7} {ref_rate:>10.0f} {rate:>10.0f} {limit:>10.0f} "
            f"{rate / ref_rate:>8.2f} {rate / limit:>9.2f} {peak:>9.0f}  {same!s:<5} {repeats:>7}"
        )
        if args.processes:
            line += f"  {steps / p_wall:>10.0f} {steps / p_wall / limit:>10.2f}"
        print(line, flush=True)
    print(f"load average after: {load_average()}")


def memory_check(args) -> None:
    env_id, policies = "mo-humanoid-v5", args.memory_policies
    weights = random_population(env_id, policies, args.seed)
    workers = args.workers or os.cpu_count() or 1
    _, steps, wall, peak = engine_run(env_id, weights, args.episodes, args.seed, None, workers)
    print(
        f"{env_id}: {policies} policies x {args.episodes} episodes, {steps} steps in {wall:.1f} s; "
        f"engine process peak resident memory {peak:.0f} MiB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", nargs="+", default=list(PAPER_ENVIRONMENTS))
    parser.add_argument("--policies", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--max-episode-steps", type=int, default=None)
    parser.add_argument("--workers", type=int, default=None, help="engine workers (default: cores)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--repeats", type=int, default=5, help="report the best of at least this many"
    )
    parser.add_argument(
        "--processes",
        action="store_true",
        help="also time one engine process per worker, each on a share of the policies",
    )
    parser.add_argument(
        "--memory", action="store_true", help="peak memory of the engine on mo-humanoid-v5 only"
    )
    parser.add_argument("--memory-policies", type=int, default=200)
    args = parser.parse_args()
    if args.memory:
        memory_check(args)
    else:
        speed_table(args)


if __name__ == "__main__":
    main()
