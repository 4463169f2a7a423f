"""OMOPSO (Sierra & Coello 2005) as a pymoo ``Algorithm``, in the paper's and the classic form.

One generation: every particle picks a leader by binary tournament on crowding distance, moves
(``v = w·v + c1·r1·(pBest − x) + c2·r2·(L − x)``, ``x = x + v``, confined to the bounds), is
mutated and evaluated; then the personal bests, the leaders (the non-dominated particles, cut by
crowding distance), the ε-archive and the leaders' crowding distances are refreshed. The result
(``algorithm.opt``, ``res.X`` / ``res.F``) is the ε-archive.

Evaluations go through pymoo's evaluator only, one swarm per generation: ``("n_gen", G)`` costs
exactly ``G × pop_size`` evaluations, the initial swarm being generation 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.termination.max_eval import MaximumFunctionCallTermination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.display.multi import MultiObjectiveOutput

from ..archive import (
    EPSILON_RULES,
    crowding_distance,
    resolve_epsilon,
    sanitize_objectives,
    update_epsilon_archive,
    update_leaders,
)
from ..errors import UserError
from ..operators import (
    BOUNDARY_RULES,
    binary_tournament,
    confine_to_bounds,
    inertia_schedule,
    mutation_thirds,
    non_uniform_mutation,
    polynomial_mutation,
    uniform_mutation,
    update_personal_best,
    update_velocity,
)

VARIANTS = ("paper", "classic")

# Keywords that go on to pymoo's Algorithm.
ALGORITHM_KEYWORDS = frozenset(
    {
        "termination",
        "display",
        "callback",
        "archive",
        "return_least_infeasible",
        "save_history",
        "verbose",
        "seed",
        "evaluator",
    }
)

Coefficient = float | tuple[float, float]


@dataclass(frozen=True)
class OMOPSOParameters:
    """The hyper-parameters of one OMOPSO configuration (the defaults are the paper's).

    ``inertia``: for ``variant="paper"`` the ``(start, end)`` of a linear fall over the run; for
    ``"classic"`` the ``(low, high)`` of a uniform draw per particle and generation.
    ``c1``, ``c2``: a constant, or ``(low, high)`` drawn uniformly per particle and generation.
    ``mutation_probability``: per variable; ``None`` = ``1 / n_var``.
    ``epsilon``: the ε of the ε-archive (the side of its boxes under ``epsilon_rule="box"``):
    a number, one per objective, or ``"auto"`` = ``epsilon_fraction`` × the range of each
    objective over the archive and the solutions offered to it, recomputed at every update.
    ``archive_capacity`` / ``leaders_capacity``: ``math.inf`` = unbounded; leaders ``None`` =
    ``pop_size``.
    """

    variant: str = "paper"
    pop_size: int = 20
    inertia: tuple[float, float] = (0.5, 0.1)
    c1: Coefficient = 1.5
    c2: Coefficient = 1.5
    random_per_dimension: bool = False
    mutation_probability: float | None = 0.1
    distribution_index: float = 15.0
    perturbation: float = 0.5
    epsilon: float | tuple[float, ...] | str = "auto"
    epsilon_fraction: float = 0.0075
    epsilon_rule: str = "box"
    archive_capacity: float = 100
    leaders_capacity: float | None = None
    boundary: str = "reverse"

    @classmethod
    def for_variant(cls, variant: str = "paper", pop_size: int = 20, **overrides: Any):
        """The parameters of ``variant``, with the non-``None`` ``overrides`` applied."""
        if variant not in VARIANTS:
            raise UserError(
                f"unknown OMOPSO variant {variant!r}; choose from: {', '.join(VARIANTS)}"
            )
        if variant == "paper":
            defaults: dict[str, Any] = {}
        else:
            defaults = {
                "inertia": (0.1, 0.5),
                "c1": (1.5, 2.0),
                "c2": (1.5, 2.0),
                "mutation_probability": None,
                "epsilon": 0.0075,
                "archive_capacity": math.inf,
                "leaders_capacity": 100,
            }
        chosen = {key: value for key, value in overrides.items() if value is not None}
        parameters = cls(variant=variant, pop_size=pop_size, **{**defaults, **chosen})
        parameters.check()
        return parameters

    def check(self) -> None:
        """Raise ``UserError`` for a value out of range."""
        if not (isinstance(self.pop_size, int | np.integer) and self.pop_size >= 1):
            raise UserError(f"pop_size must be a positive integer, got {self.pop_size!r}")
        if len(self.inertia) != 2 or min(self.inertia) < 0:
            raise UserError(f"inertia must be a pair of numbers >= 0, got {self.inertia!r}")
        if self.variant == "classic" and self.inertia[0] > self.inertia[1]:
            raise UserError(f"classic inertia is a range (low, high), got {self.inertia!r}")
        for name in ("c1", "c2"):
            value = getattr(self, name)
            low, high = (value, value) if np.isscalar(value) else tuple(value)
            if not 0 <= low <= high:
                raise UserError(f"{name} must be >= 0 or a pair 0 <= low <= high, got {value!r}")
        p = self.mutation_probability
        if p is not None and not 0 <= p <= 1:
            raise UserError(f"mutation_probability must lie in [0, 1], got {p}")
        if self.distribution_index < 0:
            raise UserError(f"distribution_index must be >= 0, got {self.distribution_index}")
        if self.perturbation <= 0:
            raise UserError(f"perturbation must be positive, got {self.perturbation}")
        if isinstance(self.epsilon, str):
            if self.epsilon != "auto":
                raise UserError(f"epsilon must be a number or 'auto', got {self.epsilon!r}")
        elif np.any(np.asarray(self.epsilon, dtype=float) < 0):
            raise UserError(f"epsilon must be >= 0, got {self.epsilon!r}")
        if not 0 <= self.epsilon_fraction:
            raise UserError(f"epsilon_fraction must be >= 0, got {self.epsilon_fraction}")
        if self.epsilon_rule not in EPSILON_RULES:
            raise UserError(
                f"unknown epsilon_rule {self.epsilon_rule!r}; choose from: {', '.join(EPSILON_RULES)}"
            )
        for name in ("archive_capacity", "leaders_capacity"):
            if getattr(self, name) is not None and not getattr(self, name) >= 1:
                raise UserError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.boundary not in BOUNDARY_RULES:
            raise UserError(
                f"unknown boundary rule {self.boundary!r}; choose from: {', '.join(BOUNDARY_RULES)}"
            )


class ArchivePopulation(Population):
    """The ε-archive as a pymoo ``Population``.

    pymoo's ``Algorithm.advance`` offers every generation's infills to ``algorithm.archive.add``;
    OMOPSO's archive admits solutions only through the ε-archive update, so ``add`` leaves it as
    it is.
    """

    def add(self, solutions) -> ArchivePopulation:
        return self


def _as_coefficient(value) -> Coefficient | None:
    if value is None:
        return None
    return float(value) if np.isscalar(value) else tuple(float(v) for v in value)


def _objectives(population: Population, n_obj: int) -> np.ndarray:
    return population.get("F").reshape(len(population), n_obj).astype(float)


def _positions(population: Population, n_var: int) -> np.ndarray:
    return population.get("X").reshape(len(population), n_var).astype(float)


class OMOPSO(Algorithm):
    """OMOPSO over any bounded pymoo problem; ``res.X`` / ``res.F`` is the final ε-archive.

    ``variant="paper"`` (the default) is OMOPSO-RL as in the paper: inertia 0.5 → 0.1, c1 = c2 =
    1.5, polynomial mutation (probability 0.1, index 15), ε ``"auto"``, archive 100, leaders cut
    to the swarm size. ``variant="classic"`` is Sierra & Coello's OMOPSO as jMetal implements it:
    ``w ~ U[0.1, 0.5]``, ``c1, c2 ~ U[1.5, 2]``, non-uniform / uniform / no mutation on thirds of
    the swarm (probability ``1 / n_var``, perturbation 0.5), ε = 0.0075, an unbounded ε-archive and
    100 leaders. Any parameter left ``None`` takes its variant's value; see
    :class:`OMOPSOParameters`. Other keywords (``termination``, ``verbose``, ``callback``...) go
    to pymoo's ``Algorithm``.

    State between generations: ``pop`` (the swarm), ``velocity``, ``personal_best``, ``leaders``
    and ``leaders_crowding``, ``archive`` (= ``opt``, the ε-archive) and ``epsilon`` (the ε of the
    last archive update).
    """

    def __init__(
        self,
        pop_size: int = 20,
        variant: str = "paper",
        *,
        inertia: tuple[float, float] | None = None,
        c1: Coefficient | None = None,
        c2: Coefficient | None = None,
        random_per_dimension: bool | None = None,
        mutation_probability: float | None = None,
        distribution_index: float | None = None,
        perturbation: float | None = None,
        epsilon: float | Sequence[float] | str | None = None,
        epsilon_fraction: float | None = None,
        epsilon_rule: str | None = None,
        archive_capacity: float | None = None,
        leaders_capacity: float | None = None,
        boundary: str | None = None,
        output=None,
        **kwargs: Any,
    ) -> None:
        unknown = sorted(set(kwargs) - ALGORITHM_KEYWORDS)
        if unknown:
            raise UserError(f"unknown OMOPSO option(s): {', '.join(unknown)}")
        self._epsilon_archive: ArchivePopulation | None = None
        super().__init__(output=output or MultiObjectiveOutput(), **kwargs)
        if isinstance(epsilon, Sequence) and not isinstance(epsilon, str):
            epsilon = tuple(float(e) for e in epsilon)
        self.parameters = OMOPSOParameters.for_variant(
            variant,
            pop_size,
            inertia=None if inertia is None else tuple(float(w) for w in inertia),
            c1=_as_coefficient(c1),
            c2=_as_coefficient(c2),
            random_per_dimension=random_per_dimension,
            mutation_probability=mutation_probability,
            distribution_index=distribution_index,
            perturbation=perturbation,
            epsilon=epsilon,
            epsilon_fraction=epsilon_fraction,
            epsilon_rule=epsilon_rule,
            archive_capacity=archive_capacity,
            leaders_capacity=leaders_capacity,
            boundary=boundary,
        )
        self.pop_size = self.parameters.pop_size
        self.velocity: np.ndarray | None = None
        self.personal_best: Population | None = None
        self.leaders: Population | None = None
        self.leaders_crowding: np.ndarray | None = None
        self.epsilon: np.ndarray | None = None
        self.mutation_probability: float | None = None

    # pymoo's ``archive`` slot holds the ε-archive; its only other use (keeping every infill)
    # does not apply to OMOPSO.
    @property
    def archive(self) -> ArchivePopulation | None:
        """The ε-archive (a pymoo ``Population``), ``None`` before the first generation."""
        return self._epsilon_archive

    @archive.setter
    def archive(self, value) -> None:
        if value is not None and value is not self._epsilon_archive:
            raise UserError("OMOPSO keeps its own ε-archive; it takes no 'archive' option")

    def _setup(self, problem: Problem, **kwargs) -> None:
        if not problem.has_bounds():
            raise UserError("OMOPSO needs a problem with lower and upper bounds (xl, xu)")
        self.xl, self.xu = (np.asarray(b, dtype=float) for b in problem.bounds())
        epsilon = self.parameters.epsilon
        if isinstance(epsilon, tuple) and len(epsilon) not in (1, problem.n_obj):
            raise UserError(
                f"epsilon has {len(epsilon)} values for a problem of {problem.n_obj} objectives"
            )
        p = self.parameters.mutation_probability
        self.mutation_probability = 1.0 / problem.n_var if p is None else float(p)
        capacity = self.parameters.leaders_capacity
        self.leaders_capacity = self.pop_size if capacity is None else capacity

    def _initialize_infill(self) -> Population:
        """The initial swarm: positions uniform within the bounds."""
        rng, n = self.random_state, self.pop_size
        X = self.xl + rng.random((n, self.problem.n_var)) * (self.xu - self.xl)
        return Population.new(X=X)

    def _initialize_advance(self, infills: Population | None = None, **kwargs) -> None:
        """Zero velocities, pBest = start, then the first leaders and ε-archive."""
        self.velocity = np.zeros((len(infills), self.problem.n_var))
        self.personal_best = infills.copy()
        self.leaders = Population.empty()
        self._epsilon_archive = ArchivePopulation.empty()
        self._refresh(infills)

    def _infill(self) -> Population:
        """Choose leaders, update velocities and positions, mutate."""
        params, rng, n = self.parameters, self.random_state, len(self.pop)
        n_var = self.problem.n_var
        X = _positions(self.pop, n_var)
        leader = _positions(self.leaders, n_var)[binary_tournament(self.leaders_crowding, n, rng)]
        update = self.n_iter - 1  # velocity updates so far, this one included
        planned = self._planned_generations()
        if params.variant == "paper":
            inertia = inertia_schedule(update, planned - 1, *params.inertia)
        else:
            inertia = rng.uniform(*params.inertia, size=n)
        c1, c2 = self._coefficient(params.c1, n), self._coefficient(params.c2, n)
        V = update_velocity(
            self.velocity,
            X,
            _positions(self.personal_best, n_var),
            leader,
            inertia,
            c1,
            c2,
            rng,
            params.random_per_dimension,
        )
        X, V = confine_to_bounds(X + V, V, self.xl, self.xu, params.boundary)
        if params.variant == "paper":
            X = polynomial_mutation(
                X, self.xl, self.xu, self.mutation_probability, params.distribution_index, rng
            )
        else:
            non_uniform, uniform = mutation_thirds(n)
            X[non_uniform] = non_uniform_mutation(
                X[non_uniform],
                self.xl,
                self.xu,
                self.mutation_probability,
                params.perturbation,
                update,
                planned,
                rng,
            )
            X[uniform] = uniform_mutation(
                X[uniform], self.xl, self.xu, self.mutation_probability, params.perturbation, rng
            )
        self.velocity = V
        return Population.new(X=X)

    def _advance(self, infills: Population | None = None, **kwargs) -> None:
        """Absorb the evaluated swarm: personal bests, leaders, ε-archive."""
        if infills is None:
            raise ValueError("OMOPSO follows pymoo's ask-and-tell scheme: give it the infills")
        self.pop = infills
        n_obj = self.problem.n_obj
        replace = update_personal_best(
            sanitize_objectives(_objectives(infills, n_obj)),
            sanitize_objectives(_objectives(self.personal_best, n_obj)),
        )
        self.personal_best[replace] = infills[replace]
        self._refresh(infills)

    def _refresh(self, swarm: Population) -> None:
        """Leaders from old leaders ∪ swarm; the ε-archive offered the newly non-dominated."""
        params, n_obj, n_var = self.parameters, self.problem.n_obj, self.problem.n_var
        pool = Population.merge(self.leaders, swarm)
        leaders, non_dominated = update_leaders(_objectives(pool, n_obj), self.leaders_capacity)
        self.leaders = pool[leaders]
        self.leaders_crowding = crowding_distance(
            sanitize_objectives(_objectives(self.leaders, n_obj))
        )
        archive = self._epsilon_archive
        candidates = pool[non_dominated[non_dominated >= len(pool) - len(swarm)]]
        archive_F, candidate_F = _objectives(archive, n_obj), _objectives(candidates, n_obj)
        self.epsilon = resolve_epsilon(
            params.epsilon, params.epsilon_fraction, np.concatenate([archive_F, candidate_F])
        )
        kept = update_epsilon_archive(
            archive_F,
            _positions(archive, n_var),
            candidate_F,
            _positions(candidates, n_var),
            self.epsilon,
            params.archive_capacity,
            params.epsilon_rule,
        )
        merged = Population.merge(archive, candidates)
        self._epsilon_archive = merged[kept].view(ArchivePopulation)

    def _set_optimum(self) -> None:
        self.opt = self._epsilon_archive

    def _coefficient(self, value: Coefficient, n: int) -> float | np.ndarray:
        """A constant, or one uniform draw per particle from ``(low, high)``."""
        if np.isscalar(value):
            return float(value)
        return self.random_state.uniform(*value, size=n)

    def _planned_generations(self) -> float:
        """Generations of the whole run (initial swarm included), for the schedules.

        Exact for ``("n_gen", G)`` and ``("n_eval", N)``; for any other termination estimated
        from its progress (``inf`` until it reports some, which holds the schedules at their
        start).
        """
        termination = self.termination
        if isinstance(termination, MaximumGenerationTermination):
            return float(termination.n_max_gen)
        if isinstance(termination, MaximumFunctionCallTermination):
            return math.ceil(termination.n_max_evals / self.pop_size)
        done, progress = self.n_iter - 1, getattr(termination, "perc", 0.0)
        return done / progress if progress > 0 else math.inf
