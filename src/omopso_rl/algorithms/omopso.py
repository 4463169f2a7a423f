"""OMOPSO (Sierra & Coello 2005) as a pymoo ``Algorithm``: the paper's, the classic and OMOPSO-RL+.

One generation: every particle picks a leader by binary tournament on crowding distance, moves
(``v = w·v + c1·r1·(pBest − x) + c2·r2·(L − x)``, ``x = x + v``, confined to the bounds), is
mutated and evaluated; then the personal bests, the leaders (the non-dominated particles, cut by
crowding distance), the ε-archive and the leaders' crowding distances are refreshed. The result
(``algorithm.opt``, ``res.X`` / ``res.F``) is the ε-archive.

Evaluations go through pymoo's evaluator only, ``pop_size`` per generation: ``("n_gen", G)``
costs exactly ``G × pop_size`` evaluations, the initial swarm being generation 1. OMOPSO-RL+
(``variant="plus"``) may give part of each generation's evaluations to local steps around
archive members and to re-evaluations of archive members; its swarm is then smaller by as many.

Each choice that differs between the variants (inertia, mutation, crowding measure, velocity
limit, local search) is resolved once at setup into a small operator, so one generation reads
the same for all of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.termination.max_eval import MaximumFunctionCallTermination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.display.multi import MultiObjectiveOutput

from ..archive import (
    CROWDING_MEASURES,
    EPSILON_RULES,
    crowding,
    resolve_epsilon,
    sanitize_objectives,
    update_epsilon_archive,
    update_leaders,
)
from ..errors import UserError
from ..local_search import LOCAL_SEARCHES, EvolutionStrategyStep, GaussianStep
from ..operators import (
    BOUNDARY_RULES,
    binary_tournament,
    clamp_velocity,
    coefficient_schedule,
    confine_to_bounds,
    constriction_coefficient,
    inertia_schedule,
    mutated_particles,
    mutation_thirds,
    non_uniform_mutation,
    polynomial_mutation,
    uniform_mutation,
    update_personal_best,
    update_velocity,
)

VARIANTS = ("paper", "classic", "plus")
INERTIA_RULES = ("schedule", "uniform")
MUTATIONS = ("polynomial", "thirds")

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

# OMOPSO-RL+'s additions to the paper's variant, each a set of parameters that can be switched
# on alone (the ablation of docs/algorithm.md measures each one).
PLUS_ADDITIONS: dict[str, dict[str, Any]] = {
    # SMPSO's velocity rules (coefficients in [1.5, 2.5], constriction, |v| <= half the range),
    # the coefficients' range falling to the paper's c1 = c2 = 1.5 over the run.
    "velocity": {
        "c1": (1.5, 2.5),
        "c2": (1.5, 2.5),
        "constriction": True,
        "velocity_limit": 0.5,
        "acceleration_end": 1.5,
    },
    # SMPSO's mutation: probability 1/n_var, index 20, on a sixth of the swarm.
    "mutation": {"mutation_probability": None, "distribution_index": 20.0, "mutated_share": 1 / 6},
    # Truncation and leader tournament by the special crowding distance (weights and returns).
    "crowding": {"crowding": "decision-objective"},
    # (1+1)-style Gaussian steps around archive members, a fifth of each generation's budget.
    "local_search": {"local_search": "gaussian", "local_search_share": 0.2},
    # Re-evaluation of archive members, a tenth of each generation's budget.
    "reevaluation": {"reevaluation_share": 0.1},
    # An unbounded ε-archive, as jMetal's (its ε-grid still bounds it).
    "archive": {"archive_capacity": math.inf},
}
# The additions OMOPSO-RL+ keeps (the measurements behind the choice: docs/algorithm.md).
PLUS_KEPT = ("velocity", "mutation", "local_search", "archive")

# The defaults of each variant; any parameter not listed keeps the dataclass default (the paper's).
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {},
    "classic": {
        "inertia": (0.1, 0.5),
        "inertia_rule": "uniform",
        "c1": (1.5, 2.0),
        "c2": (1.5, 2.0),
        "mutation": "thirds",
        "mutation_probability": None,
        "epsilon": 0.0075,
        "archive_capacity": math.inf,
        "leaders_capacity": 100,
    },
    "plus": {key: value for name in PLUS_KEPT for key, value in PLUS_ADDITIONS[name].items()},
}


@dataclass(frozen=True)
class OMOPSOParameters:
    """The hyper-parameters of one OMOPSO configuration (the defaults are the paper's).

    ``inertia``: with ``inertia_rule="schedule"`` the ``(start, end)`` of a linear fall over the
    run; with ``"uniform"`` the ``(low, high)`` of a uniform draw per particle and generation.
    ``c1``, ``c2``: a constant, or ``(low, high)`` drawn uniformly per particle and generation.
    ``acceleration_end``: ``None`` keeps them; else both move linearly from their value to this
    one (a constant or a range) over the first ``acceleration_span`` of the run.
    ``mutation``: ``"polynomial"`` (on ``mutated_share`` of the swarm) or ``"thirds"``
    (jMetal's non-uniform / uniform / none); ``mutation_probability``: per variable, ``None`` =
    ``1 / n_var``.
    ``epsilon``: the ε of the ε-archive (the side of its boxes under ``epsilon_rule="box"``):
    a number, one per objective, or ``"auto"`` = ``epsilon_fraction`` × the range of each
    objective over the archive and the solutions offered to it, recomputed at every update.
    ``archive_capacity`` / ``leaders_capacity``: ``math.inf`` = unbounded; leaders ``None`` =
    ``pop_size``.
    ``initial_scale``: ``(smallest, largest)`` share of the bounds the initial positions span
    around the centre of the box, spread geometrically over the initial generation (``(1, 1)``,
    the default: uniform over the whole box).

    OMOPSO-RL+'s additions, each off in the paper's and the classic variant:
    ``crowding``: the measure that truncates the archive and the leaders and decides the leader
    tournament, ``"objective"`` (NSGA-II's crowding distance) or ``"decision-objective"`` (the
    special crowding distance over weights and returns); ``velocity_limit``: ``|v|`` at most
    this fraction of the bounds' range (``None``: no limit); ``constriction``: SMPSO's factor χ
    on the velocity; ``local_search``: ``"none"`` or ``"gaussian"`` (module
    :mod:`omopso_rl.local_search`) with ``local_search_share`` of each generation's evaluations
    and initial step ``local_search_sigma``; ``reevaluation_share``: the share of each
    generation's evaluations that re-evaluates archive members (their returns become the mean
    of every evaluation they had).
    """

    variant: str = "paper"
    pop_size: int = 20
    inertia: tuple[float, float] = (0.5, 0.1)
    inertia_rule: str = "schedule"
    c1: Coefficient = 1.5
    c2: Coefficient = 1.5
    acceleration_end: Coefficient | None = None
    acceleration_span: float = 1.0
    random_per_dimension: bool = False
    mutation: str = "polynomial"
    mutation_probability: float | None = 0.1
    distribution_index: float = 15.0
    mutated_share: float = 1.0
    perturbation: float = 0.5
    epsilon: float | tuple[float, ...] | str = "auto"
    epsilon_fraction: float = 0.0075
    epsilon_rule: str = "box"
    archive_capacity: float = 100
    leaders_capacity: float | None = None
    boundary: str = "reverse"
    crowding: str = "objective"
    velocity_limit: float | None = None
    constriction: bool = False
    local_search: str = "none"
    local_search_share: float = 0.0
    local_search_sigma: float = 0.05
    reevaluation_share: float = 0.0
    initial_scale: tuple[float, float] = (1.0, 1.0)

    @classmethod
    def for_variant(cls, variant: str = "paper", pop_size: int = 20, **overrides: Any):
        """The parameters of ``variant``, with the non-``None`` ``overrides`` applied."""
        if variant not in VARIANTS:
            raise UserError(
                f"unknown OMOPSO variant {variant!r}; choose from: {', '.join(VARIANTS)}"
            )
        chosen = {key: value for key, value in overrides.items() if value is not None}
        defaults = VARIANT_DEFAULTS[variant]
        parameters = cls(variant=variant, pop_size=pop_size, **{**defaults, **chosen})
        parameters.check()
        return parameters

    @property
    def local_search_evaluations(self) -> int:
        """Evaluations per generation given to local steps."""
        return 0 if self.local_search == "none" else round(self.local_search_share * self.pop_size)

    @property
    def reevaluations(self) -> int:
        """Evaluations per generation given to re-evaluating archive members."""
        return round(self.reevaluation_share * self.pop_size)

    @property
    def swarm_size(self) -> int:
        """Particles moved per generation: ``pop_size`` less the local and re-evaluations."""
        return self.pop_size - self.local_search_evaluations - self.reevaluations

    def check(self) -> None:
        """Raise ``UserError`` for a value out of range."""
        if not (isinstance(self.pop_size, int | np.integer) and self.pop_size >= 1):
            raise UserError(f"pop_size must be a positive integer, got {self.pop_size!r}")
        if len(self.inertia) != 2 or min(self.inertia) < 0:
            raise UserError(f"inertia must be a pair of numbers >= 0, got {self.inertia!r}")
        _choice("inertia_rule", self.inertia_rule, INERTIA_RULES)
        if self.inertia_rule == "uniform" and self.inertia[0] > self.inertia[1]:
            raise UserError(f"a uniform inertia is a range (low, high), got {self.inertia!r}")
        for name in ("c1", "c2", "acceleration_end"):
            value = getattr(self, name)
            if value is None:  # acceleration_end: no schedule
                continue
            low, high = (value, value) if np.isscalar(value) else tuple(value)
            if not 0 <= low <= high:
                raise UserError(f"{name} must be >= 0 or a pair 0 <= low <= high, got {value!r}")
        if not 0 < self.acceleration_span <= 1:
            raise UserError(f"acceleration_span must lie in (0, 1], got {self.acceleration_span}")
        _choice("mutation", self.mutation, MUTATIONS)
        p = self.mutation_probability
        if p is not None and not 0 <= p <= 1:
            raise UserError(f"mutation_probability must lie in [0, 1], got {p}")
        if self.distribution_index < 0:
            raise UserError(f"distribution_index must be >= 0, got {self.distribution_index}")
        if not 0 <= self.mutated_share <= 1:
            raise UserError(f"mutated_share must lie in [0, 1], got {self.mutated_share}")
        if self.perturbation <= 0:
            raise UserError(f"perturbation must be positive, got {self.perturbation}")
        if isinstance(self.epsilon, str):
            if self.epsilon != "auto":
                raise UserError(f"epsilon must be a number or 'auto', got {self.epsilon!r}")
        elif np.any(np.asarray(self.epsilon, dtype=float) < 0):
            raise UserError(f"epsilon must be >= 0, got {self.epsilon!r}")
        if not 0 <= self.epsilon_fraction:
            raise UserError(f"epsilon_fraction must be >= 0, got {self.epsilon_fraction}")
        _choice("epsilon_rule", self.epsilon_rule, EPSILON_RULES)
        for name in ("archive_capacity", "leaders_capacity"):
            if getattr(self, name) is not None and not getattr(self, name) >= 1:
                raise UserError(f"{name} must be at least 1, got {getattr(self, name)}")
        _choice("boundary rule", self.boundary, BOUNDARY_RULES)
        _choice("crowding", self.crowding, tuple(CROWDING_MEASURES))
        if self.velocity_limit is not None and not self.velocity_limit > 0:
            raise UserError(f"velocity_limit must be positive, got {self.velocity_limit}")
        _choice("local_search", self.local_search, LOCAL_SEARCHES)
        for name in ("local_search_share", "reevaluation_share"):
            if not 0 <= getattr(self, name) < 1:
                raise UserError(f"{name} must lie in [0, 1), got {getattr(self, name)}")
        if not 0 < self.local_search_sigma <= 0.5:
            raise UserError(
                f"local_search_sigma must lie in (0, 0.5], got {self.local_search_sigma}"
            )
        if self.swarm_size < 1:
            raise UserError(
                f"local search and re-evaluation leave no particle of a swarm of {self.pop_size}"
            )
        if (
            len(self.initial_scale) != 2
            or not 0 < self.initial_scale[0] <= self.initial_scale[1] <= 1
        ):
            raise UserError(
                f"initial_scale must be a pair 0 < smallest <= largest <= 1, got {self.initial_scale!r}"
            )


def _choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise UserError(f"unknown {name} {value!r}; choose from: {', '.join(choices)}")


class ArchivePopulation(Population):
    """The ε-archive as a pymoo ``Population``.

    pymoo's ``Algorithm.advance`` offers every generation's infills to ``algorithm.archive.add``;
    OMOPSO's archive admits solutions only through the ε-archive update, so ``add`` leaves it as
    it is.
    """

    def add(self, solutions) -> ArchivePopulation:
        return self


def _as_coefficient(value: float | Sequence[float] | None) -> float | tuple[float, ...] | None:
    """A float, or a tuple of floats (a pair once ``OMOPSOParameters.check`` has passed)."""
    if value is None:
        return None
    # np.isscalar's stub narrows to numpy's scalar types, never to a float: hence the casts
    if np.isscalar(value):
        return float(cast(float, value))
    return tuple(float(v) for v in cast(Sequence[float], value))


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
    100 leaders. ``variant="plus"`` is OMOPSO-RL+ (docs/algorithm.md): the paper's variant with
    the additions of :class:`OMOPSOParameters` switched on. Any parameter left ``None`` takes its
    variant's value. Other keywords (``termination``, ``verbose``, ``callback``...) go to pymoo's
    ``Algorithm``.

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
        inertia_rule: str | None = None,
        c1: Coefficient | None = None,
        c2: Coefficient | None = None,
        acceleration_end: Coefficient | None = None,
        acceleration_span: float | None = None,
        random_per_dimension: bool | None = None,
        mutation: str | None = None,
        mutation_probability: float | None = None,
        distribution_index: float | None = None,
        mutated_share: float | None = None,
        perturbation: float | None = None,
        epsilon: float | Sequence[float] | str | None = None,
        epsilon_fraction: float | None = None,
        epsilon_rule: str | None = None,
        archive_capacity: float | None = None,
        leaders_capacity: float | None = None,
        boundary: str | None = None,
        crowding: str | None = None,
        velocity_limit: float | None = None,
        constriction: bool | None = None,
        local_search: str | None = None,
        local_search_share: float | None = None,
        local_search_sigma: float | None = None,
        reevaluation_share: float | None = None,
        initial_scale: tuple[float, float] | None = None,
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
            inertia_rule=inertia_rule,
            c1=_as_coefficient(c1),
            c2=_as_coefficient(c2),
            acceleration_end=_as_coefficient(acceleration_end),
            acceleration_span=acceleration_span,
            random_per_dimension=random_per_dimension,
            mutation=mutation,
            mutation_probability=mutation_probability,
            distribution_index=distribution_index,
            mutated_share=mutated_share,
            perturbation=perturbation,
            epsilon=epsilon,
            epsilon_fraction=epsilon_fraction,
            epsilon_rule=epsilon_rule,
            archive_capacity=archive_capacity,
            leaders_capacity=leaders_capacity,
            boundary=boundary,
            crowding=crowding,
            velocity_limit=velocity_limit,
            constriction=constriction,
            local_search=local_search,
            local_search_share=local_search_share,
            local_search_sigma=local_search_sigma,
            reevaluation_share=reevaluation_share,
            initial_scale=None if initial_scale is None else tuple(float(v) for v in initial_scale),
        )
        self.pop_size = self.parameters.pop_size
        self.velocity: np.ndarray | None = None
        self.personal_best: Population | None = None
        self.leaders: Population | None = None
        self.leaders_crowding: np.ndarray | None = None
        self.epsilon: np.ndarray | None = None
        self.mutation_probability: float | None = None
        self.initial_positions: np.ndarray | None = None

    def start_from(self, X: np.ndarray) -> None:
        """Start from the positions ``X`` (``pop_size`` rows) instead of a uniform draw of
        its own (a paired study's shared population; ``initial_scale`` still applies)."""
        self.initial_positions = np.array(X, dtype=float)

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

    # --- setup: every variant choice resolved once -------------------------------------------

    def _setup(self, problem: Problem, **kwargs) -> None:
        if not problem.has_bounds():
            raise UserError("OMOPSO needs a problem with lower and upper bounds (xl, xu)")
        params = self.parameters
        self.xl, self.xu = (np.asarray(b, dtype=float) for b in problem.bounds())
        epsilon = params.epsilon
        if isinstance(epsilon, tuple) and len(epsilon) not in (1, problem.n_obj):
            raise UserError(
                f"epsilon has {len(epsilon)} values for a problem of {problem.n_obj} objectives"
            )
        p = params.mutation_probability
        self.mutation_probability = 1.0 / problem.n_var if p is None else float(p)
        capacity = params.leaders_capacity
        self.leaders_capacity = params.swarm_size if capacity is None else capacity
        self.crowding_measure = CROWDING_MEASURES[params.crowding]
        self.mutate = self._thirds if params.mutation == "thirds" else self._polynomial
        searches: dict[str, type[GaussianStep | EvolutionStrategyStep]] = {
            "gaussian": GaussianStep,
            "es": EvolutionStrategyStep,
        }
        self.local_search = (
            searches[params.local_search](params.local_search_sigma, self.xl, self.xu)
            if params.local_search_evaluations
            else None
        )

    def _inertia(self, update: int, planned: float, n: int) -> float | np.ndarray:
        """The inertia weight of this velocity update (a schedule, or one draw per particle)."""
        if self.parameters.inertia_rule == "schedule":
            return inertia_schedule(update, planned - 1, *self.parameters.inertia)
        return self.random_state.uniform(*self.parameters.inertia, size=n)

    def _polynomial(self, X: np.ndarray, update: int, planned: float) -> np.ndarray:
        """Polynomial mutation of ``mutated_share`` of the swarm (all of it in the paper)."""
        params, rng = self.parameters, self.random_state
        assert self.mutation_probability is not None  # set by _setup
        chosen = mutated_particles(len(X), params.mutated_share)
        if chosen.all():
            return polynomial_mutation(
                X, self.xl, self.xu, self.mutation_probability, params.distribution_index, rng
            )
        X[chosen] = polynomial_mutation(
            X[chosen], self.xl, self.xu, self.mutation_probability, params.distribution_index, rng
        )
        return X

    def _thirds(self, X: np.ndarray, update: int, planned: float) -> np.ndarray:
        """jMetal's non-uniform mutation on one third, uniform on another, none on the last."""
        params, rng = self.parameters, self.random_state
        assert self.mutation_probability is not None  # set by _setup
        non_uniform, uniform = mutation_thirds(len(X))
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
        return X

    # --- one generation ----------------------------------------------------------------------

    def _initialize_infill(self) -> Population:
        """The initial swarm (and the generation's other evaluations): uniform within bounds,
        or within boxes shrunk around the centre (``initial_scale``)."""
        rng, n = self.random_state, self.pop_size
        X = self.initial_positions
        if X is None:
            X = self.xl + rng.random((n, self.problem.n_var)) * (self.xu - self.xl)
        elif X.shape == (n, self.problem.n_var):
            X = X.copy()
        else:
            raise UserError(f"initial positions of shape {X.shape}, not {(n, self.problem.n_var)}")
        smallest, largest = self.parameters.initial_scale
        if (smallest, largest) != (1.0, 1.0):
            centre = (self.xl + self.xu) / 2
            scales = rng.permutation(np.geomspace(smallest, largest, n))
            X = centre + scales[:, None] * (X - centre)
        return Population.new(X=X)

    def _initialize_advance(self, infills: Population | None = None, **kwargs) -> None:
        """Zero velocities, pBest = start, then the first leaders and ε-archive."""
        assert infills is not None  # pymoo passes the evaluated initial swarm
        swarm = infills[: self.parameters.swarm_size]
        self.pop = swarm
        self.velocity = np.zeros((len(swarm), self.problem.n_var))
        self.personal_best = swarm.copy()
        self.leaders = Population.empty()
        self._epsilon_archive = ArchivePopulation.empty()
        self._refresh(infills)

    def _infill(self) -> Population:
        """Choose leaders, update velocities and positions, mutate; then the local steps and
        re-evaluations of OMOPSO-RL+ (if any)."""
        params, rng, n = self.parameters, self.random_state, len(self.pop)
        n_var = self.problem.n_var
        # set by _initialize_advance, before the first call
        assert self.velocity is not None and self.leaders_crowding is not None
        assert self._epsilon_archive is not None
        X = _positions(self.pop, n_var)
        leader = _positions(self.leaders, n_var)[binary_tournament(self.leaders_crowding, n, rng)]
        update = self.n_iter - 1  # velocity updates so far, this one included
        planned = self._planned_generations()
        inertia = self._inertia(update, planned, n)
        c1 = self._coefficient(params.c1, n, update, planned)
        c2 = self._coefficient(params.c2, n, update, planned)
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
        if params.constriction:
            chi = constriction_coefficient(c1, c2)
            V = V * (chi[:, None] if np.ndim(chi) else chi)
        if params.velocity_limit is not None:
            V = clamp_velocity(V, self.xl, self.xu, params.velocity_limit)
        X, V = confine_to_bounds(X + V, V, self.xl, self.xu, params.boundary)
        X = self.mutate(X, update, planned)
        self.velocity = V
        parts = [X]
        # Before any evaluation succeeded the archive is empty; the leaders stand in for it.
        members = self._epsilon_archive if len(self._epsilon_archive) else self.leaders
        if self.local_search is not None:
            parts.append(
                self.local_search.propose(
                    members, self._crowding_of(members), params.local_search_evaluations, rng
                )
            )
        if params.reevaluations:
            self._reevaluated = self._choose_reevaluations(members, params.reevaluations)
            parts.append(_positions(self._reevaluated, n_var))
        return Population.new(X=np.concatenate(parts) if len(parts) > 1 else X)

    def _advance(self, infills: Population | None = None, **kwargs) -> None:
        """Absorb the evaluated swarm: personal bests, leaders, ε-archive."""
        if infills is None:
            raise ValueError("OMOPSO follows pymoo's ask-and-tell scheme: give it the infills")
        params, n_obj = self.parameters, self.problem.n_obj
        n_swarm, n_local = params.swarm_size, params.local_search_evaluations
        swarm = infills[:n_swarm]
        self.pop = swarm
        assert self.personal_best is not None  # set by _initialize_advance
        replace = update_personal_best(
            sanitize_objectives(_objectives(swarm, n_obj)),
            sanitize_objectives(_objectives(self.personal_best, n_obj)),
        )
        self.personal_best[replace] = swarm[replace]
        if self.local_search is not None:
            self.local_search.absorb(infills[n_swarm : n_swarm + n_local])
        if params.reevaluations:
            self._absorb_reevaluations(infills[n_swarm + n_local :])
        self._refresh(infills[: n_swarm + n_local])

    def _refresh(self, evaluated: Population) -> None:
        """Leaders from old leaders ∪ the evaluated; the ε-archive offered the newly non-dominated."""
        params, n_obj, n_var = self.parameters, self.problem.n_obj, self.problem.n_var
        pool = Population.merge(self.leaders, evaluated)
        measure = self.crowding_measure
        pool_X = None if measure is None else _positions(pool, n_var)
        leaders, non_dominated = update_leaders(
            _objectives(pool, n_obj), self.leaders_capacity, pool_X, measure
        )
        self.leaders = pool[leaders]
        self.leaders_crowding = self._crowding_of(self.leaders)
        archive = self._epsilon_archive
        candidates = pool[non_dominated[non_dominated >= len(pool) - len(evaluated)]]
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
            measure,
        )
        merged = Population.merge(archive, candidates)
        self._epsilon_archive = merged[kept].view(ArchivePopulation)

    def _crowding_of(self, members: Population) -> np.ndarray:
        """The crowding of ``members`` (failed rows worst) by the configured measure."""
        F = sanitize_objectives(_objectives(members, self.problem.n_obj))
        X = None if self.crowding_measure is None else _positions(members, self.problem.n_var)
        return crowding(F, X, self.crowding_measure)

    # --- re-evaluation of archive members (OMOPSO-RL+) ---------------------------------------

    def _choose_reevaluations(self, members: Population, n: int) -> Population:
        """The ``n`` members with the fewest evaluations (ties: least crowded first)."""
        counts = np.array([c or 1 for c in members.get("evaluations")])
        order = np.lexsort((-self._crowding_of(members), counts))
        return members[np.resize(order, n)]

    def _absorb_reevaluations(self, evaluated: Population) -> None:
        """Each re-evaluated member's returns become the mean of all its evaluations; members
        that this leaves dominated or ε-dominated leave the archive."""
        n_obj = self.problem.n_obj
        for member, sample in zip(self._reevaluated, evaluated, strict=True):
            count = member.get("evaluations") or 1
            F = (count * member.get("F") + sample.get("F")) / (count + 1)
            member.set("F", F)
            member.set("evaluations", count + 1)
        archive = self._epsilon_archive
        assert archive is not None and self.epsilon is not None  # set by _refresh
        F = _objectives(archive, n_obj)
        empty_F, empty_X = np.empty((0, n_obj)), np.empty((0, self.problem.n_var))
        X = _positions(archive, self.problem.n_var)
        kept = update_epsilon_archive(
            empty_F,
            empty_X,
            F,
            X,
            self.epsilon,
            self.parameters.archive_capacity,
            self.parameters.epsilon_rule,
            self.crowding_measure,
        )
        self._epsilon_archive = archive[kept].view(ArchivePopulation)

    def _set_optimum(self) -> None:
        self.opt = self._epsilon_archive

    def _coefficient(
        self, value: Coefficient, n: int, update: int, planned: float
    ) -> float | np.ndarray:
        """A constant, or one uniform draw per particle from ``(low, high)``; under an
        ``acceleration_end`` the range of this velocity update."""
        end = self.parameters.acceleration_end
        if end is not None:
            span = self.parameters.acceleration_span
            value = coefficient_schedule(value, end, update, planned - 1, span)
        if np.isscalar(value):  # the casts: see _as_coefficient
            return float(cast(float, value))
        return self.random_state.uniform(*cast(tuple[float, float], value), size=n)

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
