"""Quality of OMOPSO (both variants) against jMetalPy's OMOPSO at the same budget.

On ZDT1, ZDT2, ZDT3, ZDT6 (pymoo's and jMetalPy's standard sizes: 30, 30, 30 and 10 variables)
and DTLZ2 (12 variables, 3 objectives), each algorithm runs with a swarm of 100 for 250
generations (25,000 evaluations) on several seeds. jMetalPy's OMOPSO gets ε = 0.0075, a leader
archive of 100, uniform and non-uniform mutation with perturbation 0.5 and probability
``1 / n_var``, as its documentation sets it up. Hypervolume uses the reference point
1.1 × the nadir of pymoo's true front; IGD+ is measured against that front. The table gives
means over seeds and each hypervolume's ratio to jMetalPy's. Usage::

    python benchmarks/omopso_vs_jmetalpy.py [--seeds 5] [--problems zdt1 dtlz2] [--jobs 2]

It exits with status 1 if the classic variant falls below 99 % of jMetalPy's hypervolume on
any problem.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from concurrent.futures import ProcessPoolExecutor

import moocore
import numpy as np
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from omopso_rl.algorithms.omopso.algorithm import OMOPSO

SWARM = 100
GENERATIONS = 250
EPSILON = 0.0075
PERTURBATION = 0.5
REQUIRED_RATIO = 0.99

PROBLEMS = {
    "zdt1": {},
    "zdt2": {},
    "zdt3": {},
    "zdt6": {},
    "dtlz2": {"n_var": 12, "n_obj": 3},
}
ALGORITHMS = ("jmetalpy", "classic", "paper")


def jmetal_problem(name: str):
    from jmetal.problem.multiobjective.dtlz import DTLZ2
    from jmetal.problem.multiobjective.zdt import ZDT1, ZDT2, ZDT3, ZDT6

    kinds = {"zdt1": ZDT1, "zdt2": ZDT2, "zdt3": ZDT3, "zdt6": ZDT6}
    if name == "dtlz2":
        return DTLZ2(number_of_variables=12, number_of_objectives=3)
    return kinds[name]()


def run_jmetalpy(name: str, seed: int) -> np.ndarray:
    from jmetal.algorithm.multiobjective.omopso import OMOPSO as JMetalOMOPSO
    from jmetal.operator.mutation import NonUniformMutation, UniformMutation
    from jmetal.util.archive import CrowdingDistanceArchive
    from jmetal.util.termination_criterion import StoppingByEvaluations

    logging.getLogger("jmetal").setLevel(logging.WARNING)
    problem = jmetal_problem(name)
    probability = 1.0 / problem.number_of_variables()
    rng = np.random.default_rng(seed)
    algorithm = JMetalOMOPSO(
        problem=problem,
        swarm_size=SWARM,
        epsilon=EPSILON,
        uniform_mutation=UniformMutation(probability, perturbation=PERTURBATION, rng=rng),
        non_uniform_mutation=NonUniformMutation(
            probability, perturbation=PERTURBATION, max_iterations=GENERATIONS, rng=rng
        ),
        leaders=CrowdingDistanceArchive(100),
        termination_criterion=StoppingByEvaluations(SWARM * GENERATIONS),
        rng=rng,
    )
    algorithm.run()
    return np.array([solution.objectives for solution in algorithm.result()])


def run_ours(name: str, variant: str, seed: int) -> np.ndarray:
    problem = get_problem(name, **PROBLEMS[name])
    algorithm = OMOPSO(pop_size=SWARM, variant=variant)
    result = minimize(problem, algorithm, ("n_gen", GENERATIONS), seed=seed)
    if result.algorithm.evaluator.n_eval != SWARM * GENERATIONS:
        raise RuntimeError(f"{variant} spent {result.algorithm.evaluator.n_eval} evaluations")
    return result.F


def one_run(job: tuple[str, str, int]) -> dict:
    name, algorithm, seed = job
    start = time.perf_counter()
    F = run_jmetalpy(name, seed) if algorithm == "jmetalpy" else run_ours(name, algorithm, seed)
    seconds = time.perf_counter() - start
    front = get_problem(name, **PROBLEMS[name]).pareto_front()
    reference = 1.1 * front.max(axis=0)
    return {
        "problem": name,
        "algorithm": algorithm,
        "seed": seed,
        "hv": moocore.hypervolume(F, ref=reference),
        "igd_plus": moocore.igd_plus(F, front),
        "size": len(F),
        "seconds": seconds,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="runs per problem and algorithm")
    parser.add_argument("--problems", nargs="+", choices=sorted(PROBLEMS), default=list(PROBLEMS))
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="worker processes")
    args = parser.parse_args()

    jobs = [(p, a, s) for p in args.problems for a in ALGORITHMS for s in range(args.seeds)]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(one_run, jobs))
    wall = time.perf_counter() - start

    print(
        f"{SWARM} particles x {GENERATIONS} generations = {SWARM * GENERATIONS} evaluations, "
        f"{args.seeds} seeds; HV reference 1.1 x true nadir"
    )
    header = f"{'problem':8} {'algorithm':9} {'HV mean':>9} {'HV sd':>8} {'IGD+ mean':>10} "
    print(header + f"{'HV / jMetalPy':>14} {'archive':>8} {'s/run':>6}")
    short = []
    for name in args.problems:
        means = {}
        for algorithm in ALGORITHMS:
            mine = [r for r in rows if r["problem"] == name and r["algorithm"] == algorithm]
            hv = np.array([r["hv"] for r in mine])
            means[algorithm] = hv.mean()
            ratio = hv.mean() / means["jmetalpy"]
            if algorithm == "classic" and ratio < REQUIRED_RATIO:
                short.append(name)
            print(
                f"{name:8} {algorithm:9} {hv.mean():9.4f} {hv.std(ddof=1) if len(hv) > 1 else 0:8.4f} "
                f"{np.mean([r['igd_plus'] for r in mine]):10.5f} {ratio:14.4f} "
                f"{np.mean([r['size'] for r in mine]):8.0f} "
                f"{np.mean([r['seconds'] for r in mine]):6.1f}"
            )
    print(f"wall time {wall:.0f} s with {args.jobs} workers")
    if short:
        print(f"classic below {REQUIRED_RATIO:.0%} of jMetalPy's HV on: {', '.join(short)}")
        return 1
    print(f"classic reaches {REQUIRED_RATIO:.0%} of jMetalPy's HV on every problem")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
