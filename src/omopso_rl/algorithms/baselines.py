"""The pymoo MOEAs of the comparison: NSGA-II, NSGA-III, MOEA/D, SMS-EMOA, SPEA2, AGE-MOEA-II.

Each factory takes ``(pop_size, n_obj, **options)`` like OMOPSO-RL's, so that every algorithm
shares the network, the weight bounds, the population size, the generations and the episodes
(all set by the problem and the runner). pymoo's defaults are kept except where noted:

- NSGA-III and MOEA/D get ``reference_directions(n_obj, pop_size)``: exactly ``pop_size``
  directions, so that both keep a population of ``pop_size``;
- MOEA/D's neighbourhood is ``min(20, pop_size)`` (pymoo's 20, capped at the population), and
  one call of ``next()`` runs a whole generation (pymoo's MOEA/D evaluates one offspring per
  call, which would otherwise make every offspring a "generation" for the runner).

``options`` (a study's ``[algorithm_options.<name>]``) may set only the few scalars each
factory names as keyword parameters; their annotations are the checked schema
(:mod:`omopso_rl.algorithms.options`), and ``None`` keeps pymoo's default.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb
from typing import Annotated

import numpy as np
from pymoo.algorithms.moo.age2 import AGEMOEA2, AGEMOEA2Survival
from pymoo.algorithms.moo.moead import MOEAD
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.moo.nsga3 import NSGA3
from pymoo.algorithms.moo.sms import SMSEMOA
from pymoo.algorithms.moo.spea2 import SPEA2, SPEA2Survival
from pymoo.core.algorithm import Algorithm
from pymoo.util.ref_dirs import get_reference_directions

from ..core.errors import UserError
from .options import Range

# Seed of the Riesz s-energy directions: a constant, so that every run of a study shares them.
REFERENCE_DIRECTIONS_SEED = 1
MOEAD_NEIGHBOURS = 20

# The options a study may set are the keyword parameters of each factory below. Everything else
# (operators, offspring per generation, reference directions) stays fixed so that budgets stay
# equal.
Probability = Annotated[float, Range(0.0, 1.0)]


def _given(**options) -> dict:
    """The options given (not None): the others keep pymoo's defaults."""
    return {key: value for key, value in options.items() if value is not None}


def das_dennis_partitions(n_obj: int, n_points: int) -> int | None:
    """The number of partitions ``p`` whose Das-Dennis lattice has exactly ``n_points`` points."""
    p = 0
    while comb(p + n_obj - 1, n_obj - 1) < n_points:
        p += 1
    return p if comb(p + n_obj - 1, n_obj - 1) == n_points else None


@lru_cache(maxsize=16)
def _reference_directions(n_obj: int, n_points: int) -> np.ndarray:
    partitions = das_dennis_partitions(n_obj, n_points)
    if partitions is not None:
        return get_reference_directions("das-dennis", n_obj, n_partitions=partitions)
    return get_reference_directions("energy", n_obj, n_points, seed=REFERENCE_DIRECTIONS_SEED)


def reference_directions(n_obj: int, n_points: int) -> np.ndarray:
    """Exactly ``n_points`` weight vectors on the unit simplex of ``n_obj`` objectives.

    The Das-Dennis lattice where one has exactly ``n_points`` points (always for 2 objectives;
    e.g. 4 objectives and 20 points), otherwise Riesz s-energy points with a fixed seed.
    """
    if n_obj < 2:
        raise UserError(f"reference directions need at least 2 objectives, got {n_obj}")
    if n_points < 1:
        raise UserError(f"the number of reference directions must be positive, got {n_points}")
    return _reference_directions(int(n_obj), int(n_points)).copy()


def make_nsga2(pop_size: int, n_obj: int, *, eliminate_duplicates: bool | None = None) -> Algorithm:
    """NSGA-II with pymoo's defaults (SBX, polynomial mutation, crowding distance)."""
    return NSGA2(pop_size=pop_size, **_given(eliminate_duplicates=eliminate_duplicates))


def make_nsga3(pop_size: int, n_obj: int, *, eliminate_duplicates: bool | None = None) -> Algorithm:
    """NSGA-III with ``pop_size`` reference directions and a population of ``pop_size``."""
    return NSGA3(
        ref_dirs=reference_directions(n_obj, pop_size),
        pop_size=pop_size,
        **_given(eliminate_duplicates=eliminate_duplicates),
    )


class GenerationwiseMOEAD(MOEAD):
    """pymoo's MOEA/D whose ``next()`` runs one whole generation (``pop_size`` offspring).

    The search is pymoo's, offspring by offspring; only the unit of ``next()`` changes, so that
    the runner records one history row per generation as it does for the other algorithms.
    """

    def next(self) -> None:
        if not self.is_initialized:
            super().next()
            return
        generation = self.n_iter
        while self.n_iter == generation and not self.termination.has_terminated():
            super().next()


def make_moead(
    pop_size: int,
    n_obj: int,
    *,
    n_neighbors: int | None = None,
    prob_neighbor_mating: Probability | None = None,
) -> Algorithm:
    """MOEA/D (pymoo's decomposition: Tchebycheff for 2 objectives, PBI beyond)."""
    options = _given(n_neighbors=n_neighbors, prob_neighbor_mating=prob_neighbor_mating)
    options.setdefault("n_neighbors", min(MOEAD_NEIGHBOURS, pop_size))
    if not 2 <= options["n_neighbors"] <= pop_size:
        raise UserError(f"n_neighbors must lie in [2, {pop_size}], got {options['n_neighbors']}")
    return GenerationwiseMOEAD(ref_dirs=reference_directions(n_obj, pop_size), **options)


def make_smsemoa(
    pop_size: int,
    n_obj: int,
    *,
    eliminate_duplicates: bool | None = None,
    normalize: bool | None = None,
) -> Algorithm:
    """SMS-EMOA with pymoo's defaults (``pop_size`` offspring per generation)."""
    return SMSEMOA(
        pop_size=pop_size,
        **_given(eliminate_duplicates=eliminate_duplicates, normalize=normalize),
    )


def make_spea2(pop_size: int, n_obj: int, *, eliminate_duplicates: bool | None = None) -> Algorithm:
    """SPEA2 with pymoo's defaults (SBX, polynomial mutation, ``pop_size`` offspring).

    Its survival is built anew for every run: pymoo's default instance, shared by every SPEA2 of
    a process, keeps the normalisation of the runs before.
    """
    return SPEA2(
        pop_size=pop_size,
        survival=SPEA2Survival(normalize=True),
        **_given(eliminate_duplicates=eliminate_duplicates),
    )


def project_on_manifold(points: np.ndarray, p: float) -> np.ndarray:
    """Each row divided by the p-norm of its positive part; a row whose norm is 0 stays as it is."""
    norm = np.sum(np.where(points > 0, points, 0.0) ** p, axis=-1) ** (1 / p)
    scale = np.divide(1.0, norm, out=np.ones_like(norm), where=norm > 0)
    return points * scale[..., None]


def manifold_distances(front: np.ndarray, p: float) -> np.ndarray:
    """AGE-MOEA-II's distances between the members of a normalised front on its p-manifold.

    The same measure as pymoo's compiled ``pairwise_distances`` (straight lines between the
    projected points when ``p`` is near 1, else the path through their projected midpoint), where
    a point whose projection divides by zero (a normalised point at the origin, or one whose
    coordinates vanish when raised to ``p``) stays where it is.
    """
    projected = project_on_manifold(front, p)
    if 0.95 < p < 1.05:
        distances = np.linalg.norm(projected[:, None] - projected[None], axis=-1)
    else:
        middle = project_on_manifold(0.5 * projected[:, None] + 0.5 * projected[None], p)
        distances = np.linalg.norm(projected[:, None] - middle, axis=-1)
        distances += np.linalg.norm(projected[None] - middle, axis=-1)
    np.fill_diagonal(distances, 0.0)
    return distances


class GuardedAGEMOEA2Survival(AGEMOEA2Survival):
    """pymoo's AGE-MOEA-II survival, which no longer stops a run by dividing by zero.

    pymoo's compiled ``pairwise_distances`` raises ``ZeroDivisionError`` when a member of the
    normalised first front has a zero p-norm (it happened on ZDT2 after 76 generations of 100).
    Only then are the distances computed again by :func:`manifold_distances`; every other
    generation is pymoo's own, so runs that pymoo finishes are unchanged.
    """

    @staticmethod
    def pairwise_distances(front: np.ndarray, p: float) -> np.ndarray:
        try:
            return AGEMOEA2Survival.pairwise_distances(front, p)
        except ZeroDivisionError:
            return manifold_distances(front, p)


def make_agemoea2(
    pop_size: int, n_obj: int, *, eliminate_duplicates: bool | None = None
) -> Algorithm:
    """AGE-MOEA-II with pymoo's defaults (SBX, polynomial mutation, ``pop_size`` offspring).

    Its survival is :class:`GuardedAGEMOEA2Survival`, pymoo's with a guard for a zero norm.
    """
    algorithm = AGEMOEA2(pop_size=pop_size, **_given(eliminate_duplicates=eliminate_duplicates))
    algorithm.survival = GuardedAGEMOEA2Survival()
    return algorithm
