"""The evaluations a generation spends on archive members besides the swarm (OMOPSO-RL+).

Two components, each chosen at setup, each with a "none" that proposes no rows: local steps
around archive members (:mod:`omopso_rl.algorithms.omopso.local_search`) and re-evaluations of archive members
(their returns become the mean of every evaluation they had). Each proposes rows for the
generation's one evaluation call (``propose``) and takes them back evaluated (``absorb``),
returning the ε-archive as it leaves it.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.population import Population

from .archive import ArchivePopulation, Crowding, EpsilonArchive, positions
from .local_search import EvolutionStrategyStep, GaussianStep
from .parameters import OMOPSOParameters

SEARCHES: dict[str, type[GaussianStep | EvolutionStrategyStep]] = {
    "gaussian": GaussianStep,
    "es": EvolutionStrategyStep,
}


class LocalSteps:
    """``n`` local steps per generation by ``search`` around members chosen by crowding."""

    def __init__(self, search: GaussianStep | EvolutionStrategyStep, n: int, crowding: Crowding):
        self.search, self.n, self.crowding = search, n, crowding

    def propose(self, members: Population, rng: np.random.Generator) -> np.ndarray:
        return self.search.propose(members, self.crowding(members), self.n, rng)

    def absorb(
        self, evaluated: Population, archive: ArchivePopulation, epsilon: np.ndarray | None
    ) -> ArchivePopulation:
        """Adapt the steps from their evaluated children; the archive is offered them later,
        with the swarm."""
        self.search.absorb(evaluated)
        return archive


class NoRows:
    """No local steps, or no re-evaluations: nothing proposed, nothing changed."""

    n = 0

    def __init__(self, n_var: int) -> None:
        self.n_var = n_var

    def propose(self, members: Population, rng: np.random.Generator) -> np.ndarray:
        return np.empty((0, self.n_var))

    def absorb(
        self, evaluated: Population, archive: ArchivePopulation, epsilon: np.ndarray | None
    ) -> ArchivePopulation:
        return archive


class Reevaluation:
    """``n`` re-evaluations per generation of the members with the fewest evaluations."""

    def __init__(self, n: int, crowding: Crowding, archive: EpsilonArchive) -> None:
        self.n, self.crowding, self.archive = n, crowding, archive
        self._chosen: Population | None = None

    def propose(self, members: Population, rng: np.random.Generator) -> np.ndarray:
        """The positions of the ``n`` members with the fewest evaluations (ties: least crowded
        first; cycling through them when there are fewer than ``n``)."""
        counts = np.array([c or 1 for c in members.get("evaluations")])
        order = np.lexsort((-self.crowding(members), counts))
        self._chosen = members[np.resize(order, self.n)]
        return positions(self._chosen, self.crowding.n_var)

    def absorb(
        self, evaluated: Population, archive: ArchivePopulation, epsilon: np.ndarray | None
    ) -> ArchivePopulation:
        """Each re-evaluated member's returns become the mean of all its evaluations; members
        that this leaves dominated or ε-dominated leave the archive."""
        assert self._chosen is not None and epsilon is not None  # proposed, then evaluated
        for member, sample in zip(self._chosen, evaluated, strict=True):
            count = member.get("evaluations") or 1
            F = (count * member.get("F") + sample.get("F")) / (count + 1)
            member.set("F", F)
            member.set("evaluations", count + 1)
        return self.archive.recheck(archive, epsilon)


MemberEvaluations = LocalSteps | Reevaluation | NoRows


def member_evaluations(
    params: OMOPSOParameters,
    xl: np.ndarray,
    xu: np.ndarray,
    crowding: Crowding,
    archive: EpsilonArchive,
) -> tuple[MemberEvaluations, MemberEvaluations]:
    """The local steps and the re-evaluations of ``params`` (either may be none)."""
    n_var = crowding.n_var
    n_local = params.local_search_evaluations
    local: MemberEvaluations = NoRows(n_var)
    if n_local:
        search = SEARCHES[params.local_search](params.local_search_sigma, xl, xu)
        local = LocalSteps(search, n_local, crowding)
    again: MemberEvaluations = NoRows(n_var)
    if params.reevaluations:
        again = Reevaluation(params.reevaluations, crowding, archive)
    return local, again
