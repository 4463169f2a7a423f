"""OMOPSO's leaders and ε-archive as pymoo populations, with their rules chosen at setup.

The array work is :mod:`omopso_rl.core.dominance`'s; here it is applied to populations: the crowding
measure (NSGA-II's or the special crowding distance), the leaders' update (capacity, measure)
and the ε-archive's update (ε fixed or ``"auto"``, box or additive dominance, capacity,
measure), each resolved once from the settings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.core.population import Population

from ...core.dominance import (
    CROWDING_MEASURES,
    CrowdingMeasure,
    crowding,
    dominates,
    non_dominated_mask,
    sanitize_objectives,
)
from .archive_updates import auto_epsilon, update_epsilon_archive, update_leaders
from .operators import binary_tournament
from .parameters import OMOPSOParameters


class ArchivePopulation(Population):
    """The ε-archive as a pymoo ``Population``.

    pymoo's ``Algorithm.advance`` offers every generation's infills to ``algorithm.archive.add``;
    OMOPSO's archive admits solutions only through the ε-archive update, so ``add`` leaves it as
    it is.
    """

    def add(self, solutions) -> ArchivePopulation:
        return self


def objectives(population: Population, n_obj: int) -> np.ndarray:
    return population.get("F").reshape(len(population), n_obj).astype(float)


def positions(population: Population, n_var: int) -> np.ndarray:
    return population.get("X").reshape(len(population), n_var).astype(float)


@dataclass(frozen=True)
class Crowding:
    """The crowding of a population's members by one measure (failed rows worst)."""

    measure: CrowdingMeasure | None
    n_obj: int
    n_var: int

    def __call__(self, members: Population) -> np.ndarray:
        F = sanitize_objectives(objectives(members, self.n_obj))
        return crowding(F, positions(members, self.n_var), self.measure)


@dataclass(frozen=True)
class AutoEpsilon:
    """ε = ``fraction`` × each objective's range over the rows offered (and the archive)."""

    fraction: float

    def __call__(self, F: np.ndarray) -> np.ndarray:
        return auto_epsilon(F, self.fraction)


@dataclass(frozen=True)
class FixedEpsilon:
    """The same ε at every update (one value, or one per objective)."""

    value: float | tuple[float, ...] | np.ndarray

    def __call__(self, F: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.value, dtype=float), (np.shape(F)[1],)).copy()


@dataclass(frozen=True)
class Leaders:
    """The leaders' update: the non-dominated rows of old leaders ∪ the evaluated."""

    capacity: float
    crowding: Crowding

    def update(self, leaders: Population, evaluated: Population) -> tuple[Population, Population]:
        """The new leaders, and the newly evaluated among the non-dominated before the cut."""
        c = self.crowding
        pool = Population.merge(leaders, evaluated)
        kept, non_dominated = update_leaders(
            objectives(pool, c.n_obj), self.capacity, positions(pool, c.n_var), c.measure
        )
        return pool[kept], pool[non_dominated[non_dominated >= len(pool) - len(evaluated)]]


@dataclass(frozen=True)
class EpsilonArchive:
    """The ε-archive's update: ε per update, the dominance rule, capacity and crowding."""

    epsilon: AutoEpsilon | FixedEpsilon
    capacity: float
    rule: str
    crowding: Crowding

    def offer(
        self, archive: Population, candidates: Population
    ) -> tuple[ArchivePopulation, np.ndarray]:
        """The archive after ``candidates`` were offered one by one, and the ε it used."""
        n_obj, n_var = self.crowding.n_obj, self.crowding.n_var
        archive_F, candidate_F = objectives(archive, n_obj), objectives(candidates, n_obj)
        epsilon = self.epsilon(np.concatenate([archive_F, candidate_F]))
        kept = update_epsilon_archive(
            archive_F,
            positions(archive, n_var),
            candidate_F,
            positions(candidates, n_var),
            epsilon,
            self.capacity,
            self.rule,
            self.crowding.measure,
        )
        merged = Population.merge(archive, candidates)
        return merged[kept].view(ArchivePopulation), epsilon

    def recheck(self, archive: Population, epsilon: np.ndarray) -> ArchivePopulation:
        """The archive's members offered again, to an empty archive, with the same ε (after
        their returns changed)."""
        n_obj, n_var = self.crowding.n_obj, self.crowding.n_var
        kept = update_epsilon_archive(
            np.empty((0, n_obj)),
            np.empty((0, n_var)),
            objectives(archive, n_obj),
            positions(archive, n_var),
            epsilon,
            self.capacity,
            self.rule,
            self.crowding.measure,
        )
        return archive[kept].view(ArchivePopulation)


def swarm_leaders(
    leaders: Population, leaders_crowding: np.ndarray, archive: Population, crowding: Crowding
) -> tuple[Population, np.ndarray]:
    """The leaders' tournament pool: the leaders with their crowding (the paper's)."""
    return leaders, leaders_crowding


def archive_leaders(
    leaders: Population, leaders_crowding: np.ndarray, archive: Population, crowding: Crowding
) -> tuple[Population, np.ndarray]:
    """The leaders' tournament pool: the ε-archive with its crowding (SMPSO's and CMOPSO's
    leaders come from their archive), the leaders while the archive is empty."""
    if not len(archive):
        return leaders, leaders_crowding
    return archive, crowding(archive)


LEADER_POOLS = {"leaders": swarm_leaders, "archive": archive_leaders}


@dataclass(frozen=True)
class LeaderDraw:
    """Each particle's leader, by binary tournament on crowding from its pool: the leaders or
    the ε-archive for every particle (``source``), or, for ``"slots"`` and ``"gated"``, the
    elitist slots (the first ``elitist_share`` of the swarm) from a pool of their own and the
    other slots from the leaders. The elitist slots' pool is the first front of their own
    particles (``"slots"``), or that front with the leaders that dominate at least one of its
    members in place of the members they dominate (``"gated"``: a leader found by the velocity
    slots enters only where it is better than an elitist particle in every objective)."""

    source: str
    elitist_share: float
    crowding: Crowding

    def __call__(
        self,
        leaders: Population,
        leaders_crowding: np.ndarray,
        archive: Population,
        swarm: Population,
        rng: np.random.Generator,
        share: float | None = None,
    ) -> np.ndarray:
        """The leaders of ``swarm``'s particles; ``share``, where given, is this generation's
        elitist share (``elitist_share_end``)."""
        n, n_var, n_obj = len(swarm), self.crowding.n_var, self.crowding.n_obj
        if self.source in LEADER_POOLS:
            pool, values = LEADER_POOLS[self.source](
                leaders, leaders_crowding, archive, self.crowding
            )
            return positions(pool, n_var)[binary_tournament(values, n, rng)]
        k = round((self.elitist_share if share is None else share) * n)
        if k == 0:  # no elitist slot in a swarm this small
            return positions(leaders, n_var)[binary_tournament(leaders_crowding, n, rng)]
        elite = swarm[:k]
        front = elite[non_dominated_mask(sanitize_objectives(objectives(elite, n_obj)))]
        if self.source == "gated":
            # the leaders that dominate a member of the front join it, and push out what they
            # dominate (the leaders do not dominate one another)
            F_front = sanitize_objectives(objectives(front, n_obj))
            F_leaders = sanitize_objectives(objectives(leaders, n_obj))
            better = dominates(F_leaders[:, None], F_front[None])
            front = Population.merge(front[~better.any(axis=0)], leaders[better.any(axis=1)])
        own = positions(front, n_var)[binary_tournament(self.crowding(front), k, rng)]
        rest = positions(leaders, n_var)[binary_tournament(leaders_crowding, n - k, rng)]
        return np.concatenate([own, rest])


def archive_rules(
    params: OMOPSOParameters, n_obj: int, n_var: int, leaders_capacity: float
) -> tuple[Crowding, Leaders, EpsilonArchive]:
    """The crowding, the leaders' and the ε-archive's update of ``params``."""
    measure = Crowding(CROWDING_MEASURES[params.crowding], n_obj, n_var)
    epsilon = (
        AutoEpsilon(params.epsilon_fraction)
        if isinstance(params.epsilon, str)
        else FixedEpsilon(params.epsilon)
    )
    archive = EpsilonArchive(epsilon, params.archive_capacity, params.epsilon_rule, measure)
    return measure, Leaders(leaders_capacity, measure), archive
