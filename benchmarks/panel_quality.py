"""The panel's algorithms on problems with known fronts: ZDT1-4, ZDT6 and DTLZ2.

Every algorithm is built by the registry as a study builds it (``make_algorithm(name, 100,
n_obj)``) and runs 100 evaluations per generation for 250 generations (25,000 evaluations) per
seed; the evaluations are counted by the problem and checked. HV uses the reference point 1.1 ×
the nadir of pymoo's true front (points beyond it count nothing), IGD+ is measured against that
front, as in ``omopso_plus_quality.py`` (DTLZ2: 3 objectives, 12 variables)::

    python benchmarks/panel_quality.py --jobs 2                      # the table of docs/algorithm.md
    python benchmarks/panel_quality.py --problems zdt1 --seeds 1 --generations 10   # a quick look

Each run's numbers are cached as one JSON file under ``--cache`` (default
``benchmarks/.cache/panel_quality``), keyed by problem, algorithm, seed and budget: a second
call only runs what is missing. COMO-CMA-ES is bi-objective: its DTLZ2 cell is "–".
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import moocore
import numpy as np
from omopso_plus_quality import GENERATIONS, POP_SIZE
from omopso_plus_quality import PROBLEMS as ALL_PROBLEMS
from pymoo.core.problem import Problem
from pymoo.problems import get_problem

from omopso_rl.algorithms.names import display_name
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.core.errors import UserError

# The known-front settings of docs/algorithm.md, shared with omopso_plus_quality.py (25,000
# evaluations: 100 x 250), on its ZDT and DTLZ problems.
PROBLEMS: dict[str, dict] = {
    name: ALL_PROBLEMS[name] for name in ("zdt1", "zdt2", "zdt3", "zdt4", "zdt6", "dtlz2")
}
LABELS = {"dtlz2": "DTLZ2 (3 obj.)"}
# OMOPSO's variants and NSGA-II beside the new algorithms; name -> (registry name, options)
ALGORITHMS: dict[str, tuple[str, dict]] = {
    "omopso-plus": ("omopso-plus", {}),
    "classic": ("omopso", {"variant": "classic"}),
    "omopso": ("omopso", {}),
    "nsga2": ("nsga2", {}),
    "mopso-cd": ("mopso-cd", {}),
    "cmopso": ("cmopso", {}),
    "spea2": ("spea2", {}),
    "agemoea2": ("agemoea2", {}),
    "como-cmaes": ("como-cmaes", {}),
    "cmaes-ws": ("cmaes-ws", {}),
    "omopso-bb": ("omopso-bb", {}),
    "omopso-h": ("omopso-h", {}),
    "omopso-h-gated": ("omopso-h", {"leader_source": "gated"}),
    "omopso-h-early50-95": ("omopso-h", {"elitist_share_end": 0.95, "elitist_share_span": 0.5}),
    "omopso-h-early90": ("omopso-h", {"elitist_share_end": 1.0, "elitist_share_span": 0.9}),
    "omopso-h-early75-95": ("omopso-h", {"elitist_share_end": 0.95, "elitist_share_span": 0.75}),
    "omopso-h-gated-early75": (
        "omopso-h",
        {"leader_source": "gated", "elitist_share_end": 1.0, "elitist_share_span": 0.75},
    ),
    "omopso-h-early50": ("omopso-h", {"elitist_share_end": 1.0, "elitist_share_span": 0.5}),
    "omopso-h-early75": ("omopso-h", {"elitist_share_end": 1.0, "elitist_share_span": 0.75}),
    "omopso-h-gated-early50": (
        "omopso-h",
        {"leader_source": "gated", "elitist_share_end": 1.0, "elitist_share_span": 0.5},
    ),
}
COLUMN = {"classic": "OMOPSO classic", "omopso": "OMOPSO-RL (paper)"}
CACHE = Path(__file__).parent / ".cache" / "panel_quality"


class Counted(Problem):
    """A pymoo test problem whose evaluations are counted, as the runner's problems are."""

    def __init__(self, name: str) -> None:
        self.inner = get_problem(name, **PROBLEMS[name])
        self.n_evaluations = 0
        super().__init__(
            n_var=self.inner.n_var, n_obj=self.inner.n_obj, xl=self.inner.xl, xu=self.inner.xu
        )

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        self.n_evaluations += len(X)
        out["F"] = self.inner.evaluate(X, return_values_of=["F"])

    def counts(self) -> dict[str, int]:
        return {"evaluations": self.n_evaluations, "episodes": 0, "steps": 0, "diverged": 0}


def one_run(job: tuple[str, str, int, int, Path]) -> dict:
    problem_name, label, seed, generations, path = job
    name, options = ALGORITHMS[label]
    problem = Counted(problem_name)
    row = {"problem": problem_name, "algorithm": label, "seed": seed, "generations": generations}
    try:
        algorithm = make_algorithm(name, POP_SIZE, problem.n_obj, dict(options))
    except UserError as error:  # e.g. COMO-CMA-ES on three objectives
        row["refused"] = str(error)
        path.write_text(json.dumps(row) + "\n")
        return row
    algorithm.setup(problem, termination=("n_gen", generations), seed=seed, verbose=False)
    start = time.perf_counter()
    while algorithm.has_next():
        algorithm.next()
    seconds = time.perf_counter() - start
    if problem.n_evaluations != POP_SIZE * generations:
        raise RuntimeError(f"{label} spent {problem.n_evaluations} evaluations")
    front = problem.inner.pareto_front()
    reference = 1.1 * front.max(axis=0)
    F = algorithm.opt.get("F")
    row.update(
        hv=float(moocore.hypervolume(F, ref=reference)),
        hv_front=float(moocore.hypervolume(front, ref=reference)),
        igd_plus=float(moocore.igd_plus(F, front)),
        front_size=int(len(F)),
        seconds=seconds,
    )
    path.write_text(json.dumps(row) + "\n")
    return row


def table(rows: list[dict], problems: list[str], algorithms: list[str]) -> str:
    """Mean HV over the seeds, problems by algorithms, the best of each row in bold."""
    heads = [COLUMN.get(a) or display_name(ALGORITHMS[a][0]) for a in algorithms]
    lines = [
        "| problem | " + " | ".join(heads) + " |",
        "| --- | " + " | ".join("---:" for _ in algorithms) + " |",
    ]
    for p in problems:
        means = {}
        for a in algorithms:
            hv = [r["hv"] for r in rows if r["problem"] == p and r["algorithm"] == a and "hv" in r]
            means[a] = float(np.mean(hv)) if hv else None
        best = max((m for m in means.values() if m is not None), default=None)
        cells = []
        for a in algorithms:
            m = means[a]
            text = "–" if m is None else f"{m:.4f}"
            cells.append(f"**{text}**" if m is not None and m == best and best > 0 else text)
        lines.append(f"| {LABELS.get(p, p.upper())} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="runs per problem and algorithm")
    parser.add_argument("--problems", nargs="+", choices=list(PROBLEMS), default=list(PROBLEMS))
    parser.add_argument(
        "--algorithms", nargs="+", choices=list(ALGORITHMS), default=list(ALGORITHMS)
    )
    parser.add_argument("--generations", type=int, default=GENERATIONS)
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="worker processes")
    parser.add_argument("--cache", type=Path, default=CACHE, help="folder of cached runs")
    args = parser.parse_args()

    args.cache.mkdir(parents=True, exist_ok=True)
    jobs, rows = [], []
    for p in args.problems:
        for a in args.algorithms:
            for s in range(args.seeds):
                path = args.cache / f"{p}_{a}_seed{s}_{POP_SIZE}x{args.generations}.json"
                if path.is_file():
                    rows.append(json.loads(path.read_text()))
                else:
                    jobs.append((p, a, s, args.generations, path))
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows += list(pool.map(one_run, jobs))
    wall = time.perf_counter() - start
    print(
        f"{POP_SIZE} x {args.generations} = {POP_SIZE * args.generations} evaluations, "
        f"{args.seeds} seeds; mean HV, reference 1.1 x true nadir ({len(jobs)} runs now, "
        f"{wall:.0f} s with {args.jobs} workers; the rest from {args.cache})"
    )
    print(table(rows, args.problems, args.algorithms))
    for p in args.problems:
        fronts = [r["hv_front"] for r in rows if r["problem"] == p and "hv_front" in r]
        if fronts:
            print(f"{p}: pymoo's sampled true front {fronts[0]:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
