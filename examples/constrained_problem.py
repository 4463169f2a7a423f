"""OMOPSO on a constrained pymoo problem: feasibility-first dominance keeps the front feasible.

python examples/constrained_problem.py
"""

from __future__ import annotations

import numpy as np
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from omopso_rl import OMOPSO, igd_plus


def main() -> dict:
    problem = get_problem("srn")  # two inequality constraints, a known front
    res = minimize(problem, OMOPSO(pop_size=20), ("n_gen", 25), seed=1)
    feasible = bool(np.all(res.CV <= 0))
    known = problem.pareto_front()
    span = known.max(axis=0) - known.min(axis=0)
    # pymoo minimises: igd_plus takes maximised points, so both fronts are negated
    distance = igd_plus(-res.F / span, -known / span)
    print(f"{len(res.F)} archive members, all feasible: {feasible}, IGD+ {distance:.4f}")
    return {"res": res, "feasible": feasible, "igd_plus": distance}


if __name__ == "__main__":
    main()
