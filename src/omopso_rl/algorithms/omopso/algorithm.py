"""OMOPSO (Sierra & Coello 2005) as a pymoo ``Algorithm``: the paper's, the classic and OMOPSO-RL+.

One generation (the paper's Algorithm 1): every particle picks a leader by binary tournament on
crowding distance, moves (``v = w·v + c1·r1·(pBest − x) + c2·r2·(L − x)``, ``x = x + v``,
confined to the bounds), is mutated and evaluated; then the personal bests, the leaders (the
non-dominated particles, cut by crowding distance), the ε-archive and the leaders' crowding
distances are refreshed. The result (``algorithm.opt``, ``res.X`` / ``res.F``) is the ε-archive.

Evaluations go through pymoo's evaluator only, ``pop_size`` per generation: ``("n_gen", G)``
costs exactly ``G × pop_size`` evaluations, the initial swarm being generation 1. OMOPSO-RL+
(``variant="plus"``) may give part of each generation's evaluations to local steps around
archive members and to re-evaluations of archive members; its swarm is then smaller by as many.

The settings are declared once, in :mod:`.omopso_settings`. Each choice that differs between
the variants is resolved once at setup into a small component: the velocity rule (inertia,
coefficients, constriction, velocity limit: :mod:`.velocity`), the mutation (:mod:`.mutation`),
the crowding measure, the leaders' and the ε-archive's update (:mod:`.omopso_archive`), the
local steps and the re-evaluations (:mod:`.member_evaluations`). One generation reads the same
for all of them and branches on no setting.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.termination.max_eval import MaximumFunctionCallTermination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.display.multi import MultiObjectiveOutput

from ...core.errors import UserError
from ...core.run_settings import DEFAULTS
from .archive import ArchivePopulation, LeaderDraw, archive_rules, positions
from .member_evaluations import member_evaluations
from .mutation import mutation_of
from .operators import confine_to_bounds, elitist_share_at
from .parameters import (
    ALGORITHM_KEYWORDS,
    INERTIA_RULES,
    MUTATIONS,
    OPTIONS,
    PLUS_ADDITIONS,
    PLUS_KEPT,
    VARIANT_DEFAULTS,
    VARIANTS,
    Coefficient,
    OMOPSOParameters,
    takes_options,
)
from .survival import Swarm, survival_of
from .velocity import move_rule

# The objectives an infeasible solution is given in every objective, plus its constraint
# violation: beyond any feasible objective value, so that Pareto dominance becomes
# feasibility-first dominance (see feasibility_first).
INFEASIBLE_OBJECTIVE = 1.0e12


def feasibility_first(evaluated: Population) -> None:
    """Give each infeasible solution of ``evaluated`` (constraint violation ``CV > 0``, from
    pymoo's evaluator) the objectives ``INFEASIBLE_OBJECTIVE + CV`` in every objective.

    Every rule of OMOPSO compares solutions by Pareto dominance on ``F`` (personal bests,
    leaders, ε-archive, survival, local steps); on these objectives it is Deb's
    feasibility-first dominance, as pymoo's algorithms use it: a feasible solution dominates
    every infeasible one, and of two infeasible ones the less violating dominates. So the
    archive holds only feasible solutions once one is found. An unconstrained problem (every
    environment) is left as it is.
    """
    CV = evaluated.get("CV")
    if CV is None or not len(evaluated):
        return
    violation = np.asarray(CV, dtype=float).reshape(len(evaluated), -1).max(axis=1)
    infeasible = violation > 0
    if not infeasible.any():
        return
    F = np.array(evaluated.get("F"), dtype=float)
    F[infeasible] = INFEASIBLE_OBJECTIVE + violation[infeasible, None]
    evaluated.set("F", F)


__all__ = [
    "ALGORITHM_KEYWORDS",
    "INERTIA_RULES",
    "MUTATIONS",
    "OMOPSO",
    "PLUS_ADDITIONS",
    "PLUS_KEPT",
    "VARIANTS",
    "VARIANT_DEFAULTS",
    "ArchivePopulation",
    "Coefficient",
    "OMOPSOParameters",
]


class OMOPSO(Algorithm):
    """OMOPSO over any bounded pymoo problem; ``res.X`` / ``res.F`` is the final ε-archive.

    ``variant="paper"`` (the default) is OMOPSO-RL as in the paper: inertia 0.5 → 0.1, c1 = c2 =
    1.5, polynomial mutation (probability 0.1, index 15), ε ``"auto"``, archive 100, leaders cut
    to the swarm size. ``variant="classic"`` is Sierra & Coello's OMOPSO as jMetal implements it:
    ``w ~ U[0.1, 0.5]``, ``c1, c2 ~ U[1.5, 2]``, non-uniform / uniform / no mutation on thirds of
    the swarm (probability ``1 / n_var``, perturbation 0.5), ε = 0.0075, an unbounded ε-archive and
    100 leaders. ``variant="plus"`` is OMOPSO-RL+ (docs/algorithm.md): the paper's variant with
    the additions of :data:`PLUS_KEPT` switched on. ``variant="bare-bones"`` is OMOPSO-BB
    (bare-bones moves, elitist survival) and ``variant="hybrid"`` OMOPSO-H (OMOPSO-BB on nine
    slots in ten, a generational SMPSO swarm on the rest). The keyword options are the fields of
    :class:`OMOPSOParameters`; any left ``None`` takes its variant's value. Other keywords
    (``termination``, ``verbose``, ``callback``...) go to pymoo's ``Algorithm``.

    State between generations: ``pop`` (the swarm), ``velocity``, ``personal_best``, ``leaders``
    and ``leaders_crowding``, ``archive`` (= ``opt``, the ε-archive) and ``epsilon`` (the ε of the
    last archive update).
    """

    @takes_options
    def __init__(
        self,
        pop_size: int = DEFAULTS.pop_size,
        variant: str = "paper",
        *,
        output=None,
        **options: Any,
    ) -> None:
        settings = {key: value for key, value in options.items() if key in OPTIONS}
        unknown = sorted(set(options) - set(settings) - ALGORITHM_KEYWORDS)
        if unknown:
            raise UserError(f"unknown OMOPSO option(s): {', '.join(unknown)}")
        self._epsilon_archive: ArchivePopulation | None = None
        keywords = {key: value for key, value in options.items() if key not in settings}
        super().__init__(output=output or MultiObjectiveOutput(), **keywords)
        self.parameters = OMOPSOParameters.for_variant(variant, pop_size, **settings)
        self.pop_size = self.parameters.pop_size
        self.velocity: np.ndarray | None = None
        self.personal_best: Population | None = None
        self.leaders: Population | None = None
        self.leaders_crowding: np.ndarray | None = None
        self.epsilon: np.ndarray | None = None
        self.mutation_probability: float | None = None
        self.initial_positions: np.ndarray | None = None
        self._parent_velocity: np.ndarray | None = None
        self._share = self.parameters.elitist_share  # this generation's (elitist_share_end)
        self._last: dict[str, float] = {}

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
        self.crowding, self.leaders_update, self.archive_update = archive_rules(
            params, problem.n_obj, problem.n_var, self.leaders_capacity
        )
        self.draw_leaders = LeaderDraw(params.leader_source, params.elitist_share, self.crowding)
        self.move = move_rule(params, self.xl, self.xu)
        self.survival = survival_of(
            params.survival, params.personal_best_rule, params.elitist_share
        )
        self.confine = partial(confine_to_bounds, xl=self.xl, xu=self.xu, rule=params.boundary)
        self.mutate = mutation_of(params, self.xl, self.xu, self.mutation_probability)
        self.local_steps, self.reevaluation = member_evaluations(
            params, self.xl, self.xu, self.crowding, self.archive_update
        )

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
        feasibility_first(infills)
        swarm = infills[: self.parameters.swarm_size]
        self.pop = swarm
        self.velocity = np.zeros((len(swarm), self.problem.n_var))
        self.personal_best = swarm.copy()
        self.leaders = Population.empty()
        self._epsilon_archive = ArchivePopulation.empty()
        self._refresh(infills)

    def _infill(self) -> Population:
        """Leaders, velocities, positions, mutation (steps 1-4 of Algorithm 1); then the local
        steps and re-evaluations of archive members (none unless OMOPSO-RL+ asks for them)."""
        rng, n_var = self.random_state, self.problem.n_var
        # set by _initialize_advance, before the first call
        assert self.velocity is not None and self.leaders_crowding is not None
        assert self._epsilon_archive is not None
        X = positions(self.pop, n_var)
        update = self.n_iter - 1  # velocity updates so far, this one included
        planned = self._planned_generations()
        p = self.parameters
        self._share = elitist_share_at(
            p.elitist_share, p.elitist_share_end, p.elitist_share_span, update, planned
        )
        leader = self.draw_leaders(
            self.leaders, self.leaders_crowding, self._epsilon_archive, self.pop, rng, self._share
        )
        best = positions(self.personal_best, n_var)
        self._parent_velocity = self.velocity
        V = self.move(self.velocity, X, best, leader, update, planned, rng)
        X, self.velocity = self.confine(X + V, V)
        X = self.mutate(X, update, planned, rng)
        # Before any evaluation succeeded the archive is empty; the leaders stand in for it.
        members = self._epsilon_archive if len(self._epsilon_archive) else self.leaders
        steps = self.local_steps.propose(members, rng)
        again = self.reevaluation.propose(members, rng)
        return Population.new(X=np.concatenate([X, steps, again]))

    def _advance(self, infills: Population | None = None, **kwargs) -> None:
        """Absorb the evaluated generation (steps 6-9): personal bests, the local steps and
        re-evaluations, then the leaders and the ε-archive."""
        if infills is None:
            raise ValueError("OMOPSO follows pymoo's ask-and-tell scheme: give it the infills")
        feasibility_first(infills)
        n_swarm = self.parameters.swarm_size
        n_offered = n_swarm + self.local_steps.n
        assert self.personal_best is not None and self._epsilon_archive is not None
        assert self.velocity is not None and self._parent_velocity is not None
        old = Swarm(self.pop, self._parent_velocity, self.personal_best)
        moved = Swarm(infills[:n_swarm], self.velocity, self.personal_best)
        swarm, self._last = self.survival(old, moved, self.problem.n_obj, self._share)
        self.pop, self.velocity, self.personal_best = (
            swarm.particles,
            swarm.velocity,
            swarm.personal_best,
        )
        archive = self.local_steps.absorb(
            infills[n_swarm:n_offered], self._epsilon_archive, self.epsilon
        )
        self._epsilon_archive = self.reevaluation.absorb(infills[n_offered:], archive, self.epsilon)
        self._refresh(infills[:n_offered])

    def _refresh(self, evaluated: Population) -> None:
        """Leaders from old leaders ∪ the evaluated; the ε-archive offered the newly non-dominated."""
        assert self.leaders is not None and self._epsilon_archive is not None
        self.leaders, candidates = self.leaders_update.update(self.leaders, evaluated)
        self.leaders_crowding = self.crowding(self.leaders)
        self._epsilon_archive, self.epsilon = self.archive_update.offer(
            self._epsilon_archive, candidates
        )

    def diagnostics(self) -> dict[str, float]:
        """The swarm after the last generation (``diagnostics.csv``, docs/algorithm.md): the
        ε-archive's and the leaders' sizes, the mean ``|v|`` per weight, the share of weights at
        a bound, and the shares of personal bests replaced and of moved particles kept."""
        n_var = self.problem.n_var
        X = positions(self.pop, n_var)
        at_bound = (X <= self.xl) | (X >= self.xu)
        velocity = self.velocity if self.velocity is not None else np.zeros_like(X)
        return {
            "archive_size": 0 if self._epsilon_archive is None else len(self._epsilon_archive),
            "leaders": 0 if self.leaders is None else len(self.leaders),
            "mean_abs_velocity": float(np.abs(velocity).mean()),
            "at_bounds": float(at_bound.mean()),
            **self._last,
        }

    def _set_optimum(self) -> None:
        self.opt = self._epsilon_archive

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
