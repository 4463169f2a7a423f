"""pymoo's test problems by name (``zdt1``, ``zdt4``, ``dtlz2``, ...), runnable like environments.

A run on a test problem is a run like any other (``omopso-rl run --env zdt1``, a study, a
sensitivity analysis), with three differences:

- its candidates are plain decision vectors in the problem's bounds, not policy weights: the
  run folder's ``policies.npz`` holds them as ``weights`` with ``kind = "decision-vector"``
  and the bounds, and no network;
- ``front.csv`` holds the objectives in the problem's own units and sense (minimised, as pymoo
  defines them; config.json says ``"objective_sense": "minimise"``), so that a ZDT front reads
  as it does in the literature;
- evaluation is deterministic: no episodes, no steps, and no held-out evaluation.

Every evaluation goes through :meth:`TestProblem._evaluate`, where it is counted, as for a
:class:`~omopso_rl.evaluation.problem.MORLProblem`. Problems keep pymoo's default sizes (ZDT1-3: 30
variables, ZDT4 and ZDT6: 10; DTLZ: 3 objectives). ``bnh`` (Binh and Korn) and ``srn``
(Srinivas and Deb) have two inequality constraints each: pymoo's algorithms and every OMOPSO
variant prefer feasible solutions (feasibility-first dominance, docs/algorithm.md), and a
run's front then holds only feasible ones once any was found.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem
from pymoo.problems import get_problem

from .errors import UserError

# name -> (variables, objectives) with pymoo's defaults (ZDT5 is binary and left out).
TEST_PROBLEMS: dict[str, tuple[int, int]] = {
    "zdt1": (30, 2),
    "zdt2": (30, 2),
    "zdt3": (30, 2),
    "zdt4": (10, 2),
    "zdt6": (10, 2),
    "dtlz1": (7, 3),
    "dtlz2": (10, 3),
    "dtlz3": (10, 3),
    "dtlz4": (10, 3),
    "dtlz5": (10, 3),
    "dtlz6": (10, 3),
    "dtlz7": (10, 3),
    # constrained (inequality constraints g(x) <= 0), with their known fronts
    "bnh": (2, 2),
    "srn": (2, 2),
}
DECISION_VECTOR = "decision-vector"  # policies.npz ``kind`` of a test problem's run


def is_test_problem(name: str) -> bool:
    """Whether ``name`` is one of :data:`TEST_PROBLEMS`."""
    return name in TEST_PROBLEMS


def n_objectives(name: str) -> int:
    """The number of objectives of the test problem ``name``."""
    return TEST_PROBLEMS[name][1]


def objective_names(name: str) -> list[str]:
    """``f1 .. fm``, as the literature names them."""
    return [f"f{i + 1}" for i in range(n_objectives(name))]


class TestProblem(Problem):
    """One of pymoo's test problems, with its evaluations counted (minimisation)."""

    __test__ = False  # not a pytest test class
    objective_sense = "minimise"
    minimised = True  # a run records its objectives as they are
    has_episodes = False  # a candidate is a decision vector, evaluated once

    def __init__(self, name: str) -> None:
        if not is_test_problem(name):
            raise UserError(
                f"unknown test problem {name!r}; choose one of {', '.join(TEST_PROBLEMS)}"
            )
        self.name = name
        self.inner = get_problem(name)
        self.objective_names = objective_names(name)
        self.policy_spec = None  # candidates are decision vectors
        self.n_calls = 0
        self.n_evaluations = 0
        super().__init__(
            n_var=self.inner.n_var,
            n_obj=self.inner.n_obj,
            xl=np.asarray(self.inner.xl, dtype=float),
            xu=np.asarray(self.inner.xu, dtype=float),
            n_ieq_constr=self.inner.n_ieq_constr,
        )

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        X = np.atleast_2d(X)
        self.n_calls += 1
        self.n_evaluations += len(X)
        if self.n_ieq_constr:
            F, G = self.inner.evaluate(X, return_values_of=["F", "G"])
            out["G"] = np.asarray(G, dtype=float)
        else:
            F = self.inner.evaluate(X, return_values_of=["F"])
        out["F"] = np.asarray(F, dtype=float)

    def counts(self) -> dict[str, int]:
        """Evaluations so far (episodes, steps and diverged episodes are always 0)."""
        return {"evaluations": self.n_evaluations, "episodes": 0, "steps": 0, "diverged": 0}

    # A run's loop asks every problem the same (omopso_rl.run.runner.search); with no
    # episodes and no policies, F and X are the answer themselves.
    def end_generation(self) -> None:
        """Nothing to merge: no observation filter."""

    def returns_of(self, F: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The objectives ``F`` of members ``X``, as they are."""
        return F

    def policies_of(self, F: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The decision vectors ``X`` of members with objectives ``F``, as they are."""
        return X

    def saved_settings(self) -> None:
        """No evaluation settings: nothing is evaluated again."""
        return None

    def pareto_front(self, n_points: int = 200) -> np.ndarray:
        """pymoo's true Pareto front (minimised objectives)."""
        return np.asarray(self.inner.pareto_front(n_points), dtype=float)


def maximised(points: np.ndarray, config: dict) -> np.ndarray:
    """Points of a run folder (front.csv, held_out.csv) as maximised objectives.

    Environment runs store returns (higher is better) and come back unchanged; test problem
    runs store minimised objectives and come back negated.
    """
    points = np.asarray(points, dtype=float)
    return -points if config.get("objective_sense") == "minimise" else points
