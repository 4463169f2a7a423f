"""OMOPSO-RL+ on problems with known fronts: ZDT1-4, ZDT6, DTLZ2 and WFG1-9, and its ablation.

Every algorithm runs 100 individuals for 250 generations (25,000 evaluations) per seed. HV uses
the reference point 1.1 × the nadir of pymoo's true front (points beyond it count nothing),
IGD+ is measured against that front. Two sets of algorithms::

    python benchmarks/omopso_plus_quality.py                    # plus, classic, paper, NSGA-II
    python benchmarks/omopso_plus_quality.py --set ablation     # each addition alone, all kept
    python benchmarks/omopso_plus_quality.py --problems zdt4 --seeds 5 --jobs 2

The quality set prints mean HV and its ratio to the classic variant (ZDT/DTLZ) and to pymoo's
NSGA-II (WFG), and exits with status 1 unless OMOPSO-RL+ reaches HV 0.85 on ZDT4 and 99 % of
the classic variant's HV on ZDT1, ZDT2, ZDT3, ZDT6 and DTLZ2.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import moocore
import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.util.ref_dirs import get_reference_directions

from omopso_rl.algorithms.omopso.algorithm import (
    OMOPSO,
    PLUS_ADDITIONS,
    PLUS_KEPT,
    OMOPSOParameters,
)

POP_SIZE = 100
GENERATIONS = 250
ZDT4_FLOOR = 0.85
CLASSIC_RATIO = 0.99

PROBLEMS: dict[str, dict] = {
    "zdt1": {},
    "zdt2": {},
    "zdt3": {},
    "zdt4": {},
    "zdt6": {},
    "dtlz2": {"n_var": 12, "n_obj": 3},
    **{f"wfg{i}": {"n_var": 24, "n_obj": 2, "k": 4} for i in range(1, 10)},
}
PAPER = OMOPSOParameters()  # the paper's values, to switch one addition off
ALGORITHM_SETS: dict[str, dict[str, dict]] = {
    "quality": {
        "plus": {"variant": "plus"},
        "classic": {"variant": "classic"},
        "paper": {"variant": "paper"},
        "nsga2": {},
    },
    "ablation": {
        "paper": {"variant": "paper"},
        **{f"+{name}": {"variant": "paper", **options} for name, options in PLUS_ADDITIONS.items()},
        "plus": {"variant": "plus"},
        **{
            f"plus-{name}": {
                "variant": "plus",
                **{key: getattr(PAPER, key) for key in PLUS_ADDITIONS[name]},
            }
            for name in PLUS_KEPT
        },
    },
}


def true_front(name: str) -> np.ndarray:
    """pymoo's true front; for WFG 1,000 points along as many uniform directions."""
    problem = get_problem(name, **PROBLEMS[name])
    if name.startswith("wfg"):
        directions = get_reference_directions("das-dennis", problem.n_obj, n_partitions=999)
        return problem.pareto_front(ref_dirs=directions)
    return problem.pareto_front()


def one_run(job: tuple[str, str, dict, int, np.ndarray]) -> dict:
    name, label, options, seed, front = job
    problem = get_problem(name, **PROBLEMS[name])
    if label == "nsga2":
        algorithm = NSGA2(pop_size=POP_SIZE)
    else:
        algorithm = OMOPSO(pop_size=POP_SIZE, **options)
    start = time.perf_counter()
    result = minimize(problem, algorithm, ("n_gen", GENERATIONS), seed=seed)
    seconds = time.perf_counter() - start
    if result.algorithm.evaluator.n_eval != POP_SIZE * GENERATIONS:
        raise RuntimeError(f"{label} spent {result.algorithm.evaluator.n_eval} evaluations")
    reference = 1.1 * front.max(axis=0)
    F = result.opt.get("F")
    return {
        "problem": name,
        "algorithm": label,
        "seed": seed,
        "hv": float(moocore.hypervolume(F, ref=reference)),
        "hv_front": float(moocore.hypervolume(front, ref=reference)),
        "igd_plus": float(moocore.igd_plus(F, front)),
        "seconds": seconds,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=sorted(ALGORITHM_SETS), default="quality")
    parser.add_argument("--seeds", type=int, default=5, help="runs per problem and algorithm")
    parser.add_argument("--problems", nargs="+", choices=list(PROBLEMS), default=list(PROBLEMS))
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="worker processes")
    args = parser.parse_args()

    algorithms = ALGORITHM_SETS[args.set]
    fronts = {p: true_front(p) for p in args.problems}  # before any run: a failure costs nothing
    jobs = [
        (p, label, options, s, fronts[p])
        for p in args.problems
        for label, options in algorithms.items()
        for s in range(args.seeds)
    ]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(one_run, jobs))
    wall = time.perf_counter() - start

    baseline = "classic" if args.set == "quality" else "paper"
    print(
        f"{POP_SIZE} x {GENERATIONS} = {POP_SIZE * GENERATIONS} evaluations, {args.seeds} seeds; "
        "HV reference 1.1 x true nadir (the true front's HV in brackets)"
    )
    print(f"{'problem':8} {'algorithm':16} {'HV mean':>9} {'HV sd':>8} {'IGD+':>9} {'ratio':>7}")
    means: dict[tuple[str, str], float] = {}
    for name in args.problems:
        for label in algorithms:
            mine = [r for r in rows if r["problem"] == name and r["algorithm"] == label]
            hv = np.array([r["hv"] for r in mine])
            means[name, label] = hv.mean()
        first = next(iter(algorithms))
        against = "nsga2" if name.startswith("wfg") and "nsga2" in algorithms else baseline
        for label in algorithms:
            mine = [r for r in rows if r["problem"] == name and r["algorithm"] == label]
            hv = np.array([r["hv"] for r in mine])
            ratio = hv.mean() / means[name, against] if means[name, against] > 0 else float("nan")
            print(
                f"{name:8} {label:16} {hv.mean():9.4f} {hv.std(ddof=1) if len(hv) > 1 else 0:8.4f} "
                f"{np.mean([r['igd_plus'] for r in mine]):9.5f} {ratio:7.3f}"
                + (
                    f"  (front {mine[0]['hv_front']:.4f}; ratio to {against})"
                    if label == first
                    else ""
                )
            )
    print(f"wall time {wall:.0f} s with {args.jobs} workers")
    if args.set != "quality":
        return 0
    failures = []
    if "zdt4" in args.problems and means["zdt4", "plus"] < ZDT4_FLOOR:
        failures.append(f"ZDT4 HV {means['zdt4', 'plus']:.4f} < {ZDT4_FLOOR}")
    for name in ("zdt1", "zdt2", "zdt3", "zdt6", "dtlz2"):
        if name in args.problems and means[name, "plus"] < CLASSIC_RATIO * means[name, "classic"]:
            failures.append(f"{name} below {CLASSIC_RATIO:.0%} of the classic variant")
    if failures:
        print("OMOPSO-RL+ misses its targets: " + "; ".join(failures))
        return 1
    checked = [n for n in ("zdt4", "zdt1", "zdt2", "zdt3", "zdt6", "dtlz2") if n in args.problems]
    if not checked:
        print("no target problem was run (ZDT1-4, ZDT6, DTLZ2): nothing checked")
        return 0
    print(
        f"OMOPSO-RL+ meets its targets on {', '.join(checked)} "
        "(ZDT4 >= 0.85; >= 99 % of classic on ZDT1-3, ZDT6, DTLZ2)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
