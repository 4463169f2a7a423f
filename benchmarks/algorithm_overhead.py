"""The algorithm's own share of a generation's wall time: everything but evaluating policies.

Runs OMOPSO-RL and OMOPSO-RL+ at the paper's settings (swarm 20, 5 episodes, a 4-4-4 network,
full-length episodes) on one environment for a few generations, and splits each generation's
wall time into the time spent inside the problem's evaluation and the rest (the algorithm's
leaders, ε-archive, crowding, operators and local search, plus pymoo's bookkeeping)::

    python benchmarks/algorithm_overhead.py [--env mo-halfcheetah-v5] [--generations 6]

It exits with status 1 if the algorithm's share exceeds 5 % for either variant.
"""

from __future__ import annotations

import argparse
import os
import time

from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.evaluation.problem import make_problem

LIMIT = 0.05


class TimedProblem:
    """Wraps a problem's ``_evaluate`` to add up the seconds spent evaluating."""

    def __init__(self, problem) -> None:
        self.seconds = 0.0
        inner = problem._evaluate

        def timed(X, out, *args, **kwargs):
            start = time.perf_counter()
            inner(X, out, *args, **kwargs)
            self.seconds += time.perf_counter() - start

        problem._evaluate = timed


def measure(
    env_id: str, algorithm_name: str, generations: int, workers: int
) -> tuple[float, float]:
    problem = make_problem(env_id, episodes=5, seed=0, workers=workers)
    timer = TimedProblem(problem)
    algorithm = make_algorithm(algorithm_name, 20, problem.n_obj)
    algorithm.setup(problem, termination=("n_gen", generations), seed=0, verbose=False)
    start = time.perf_counter()
    while algorithm.has_next():
        algorithm.next()
    total = time.perf_counter() - start
    return total, timer.seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-halfcheetah-v5")
    parser.add_argument("--generations", type=int, default=6)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    print(
        f"{args.env}, swarm 20, 5 episodes, {args.generations} generations, {args.workers} workers"
    )
    print(f"{'algorithm':12} {'wall s':>8} {'evaluation s':>13} {'algorithm s':>12} {'share':>7}")
    worst = 0.0
    for name in ("omopso", "omopso-plus"):
        total, evaluating = measure(args.env, name, args.generations, args.workers)
        share = (total - evaluating) / total
        worst = max(worst, share)
        print(f"{name:12} {total:8.2f} {evaluating:13.2f} {total - evaluating:12.3f} {share:7.2%}")
    if worst > LIMIT:
        print(f"the algorithm's own work exceeds {LIMIT:.0%} of the wall time")
        return 1
    print(f"the algorithm's own work stays below {LIMIT:.0%} of the wall time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
