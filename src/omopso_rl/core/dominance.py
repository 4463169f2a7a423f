"""Pareto dominance and crowding distance, shared by every algorithm that keeps a front.

Everything works on objective arrays ``F`` of shape ``(n, m)`` in pymoo's sense (minimisation).
The cuts return *indices* into the rows they were given, so that the caller can carry
whatever goes with each row (a pymoo ``Individual``, a weight vector) without copying it.
OMOPSO's ε-archive and leaders are :mod:`omopso_rl.algorithms.omopso.archive_updates`.

A row holding a NaN or an infinity is a failed evaluation; :func:`sanitize_objectives` makes it
``+inf`` in every objective, the worst in every comparison, and the ε-archive never admits it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numpy as np

# A crowding measure: (objectives F, positions X) of one front -> one value per row, larger =
# less crowded. ``None`` wherever one is taken means NSGA-II's crowding distance over F alone
# (the only case where the positions may be left out).
CrowdingMeasure = Callable[[np.ndarray, np.ndarray], np.ndarray]


def sanitize_objectives(F: np.ndarray) -> np.ndarray:
    """A float copy of ``F`` whose rows with any non-finite value are ``+inf`` throughout."""
    F = np.array(F, dtype=float, ndmin=2)
    F[~np.isfinite(F).all(axis=1)] = np.inf
    return F


def dominates(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether ``a`` Pareto-dominates ``b`` (minimisation), broadcast over leading axes."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    # numpy's stubs type a reduction over an axis as ``np.bool_ | ndarray``
    return cast(np.ndarray, np.all(a <= b, axis=-1) & np.any(a < b, axis=-1))


def dominance_matrix(F: np.ndarray) -> np.ndarray:
    """``D[i, j]`` is true when row ``i`` of ``F`` dominates row ``j``."""
    F = np.asarray(F, dtype=float)
    return dominates(F[:, None, :], F[None, :, :])


def non_dominated_mask(F: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of ``F`` that no other row dominates (minimisation)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return np.zeros(0, dtype=bool)
    return cast(np.ndarray, ~dominance_matrix(F).any(axis=0))  # an axis reduction (see above)


def non_dominated_ranks(F: np.ndarray) -> np.ndarray:
    """The non-dominated rank of each row of ``F`` (0 for the first front, then 1, ...)."""
    F = np.asarray(F, dtype=float)
    dominated_by = dominance_matrix(F)
    ranks = np.full(len(F), -1)
    rank = 0
    while (ranks < 0).any():
        left = ranks < 0
        # rows no other unranked row dominates
        front = left & ~(dominated_by & left[:, None]).any(axis=0)
        ranks[front] = rank
        rank += 1
    return ranks


def elitist_survivors(F: np.ndarray, n: int) -> np.ndarray:
    """Indices of the ``n`` rows of ``F`` that NSGA-II's survival keeps: whole fronts by rank,
    the last one cut by crowding distance (larger first, ties by row order), in that order."""
    F = np.asarray(F, dtype=float)
    ranks = non_dominated_ranks(F)
    kept: list[int] = []
    for rank in range(int(ranks.max(initial=-1)) + 1):
        front = np.flatnonzero(ranks == rank)
        if len(kept) + len(front) > n:
            distance = crowding_distance(F[front])
            order = np.argsort(-distance, kind="stable")
            kept.extend(front[order[: n - len(kept)]])
            break
        kept.extend(front)
    return np.asarray(kept, dtype=int)


def first_occurrences(rows: np.ndarray) -> np.ndarray:
    """Sorted indices of the first occurrence of every distinct row of ``rows``."""
    rows = np.asarray(rows)
    if len(rows) == 0:
        return np.zeros(0, dtype=int)
    _, first = np.unique(rows, axis=0, return_index=True)
    return np.sort(first)


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """NSGA-II crowding distance of each row of ``F`` (larger = less crowded).

    Per objective the rows are sorted; the two extreme rows get ``inf`` and every other row the
    gap between its two neighbours divided by the objective's range; the distance is the sum over
    objectives. An objective with zero range adds nothing. With two rows or fewer all are ``inf``.
    """
    F = np.asarray(F, dtype=float)
    n = len(F)
    if n <= 2:
        return np.full(n, np.inf)
    order = np.argsort(F, axis=0, kind="stable")
    sorted_F = np.take_along_axis(F, order, axis=0)
    span = sorted_F[-1] - sorted_F[0]
    varies = span > 0
    gaps = np.zeros_like(sorted_F)
    gaps[1:-1] = (sorted_F[2:] - sorted_F[:-2]) / np.where(varies, span, 1.0)
    gaps[0] = gaps[-1] = np.inf
    gaps[:, ~varies] = 0.0
    distance = np.zeros_like(F)
    np.put_along_axis(distance, order, gaps, axis=0)
    return distance.sum(axis=1)


def space_crowding(Y: np.ndarray, space: str) -> np.ndarray:
    """The crowding of each row of ``Y`` (n >= 3) in one space, as the SCD defines it.

    Per column, the gap between a row's two neighbours divided by the column's range; the rows
    at the ends get, in ``"decision"`` space, twice their one gap, in ``"objective"`` space
    (minimisation) 1 for the best and 0 for the worst. The mean over the columns that have a
    range (0 where none has).
    """
    Y = np.asarray(Y, dtype=float)
    order = np.argsort(Y, axis=0, kind="stable")
    sorted_Y = np.take_along_axis(Y, order, axis=0)
    span = sorted_Y[-1] - sorted_Y[0]
    varies = span > 0
    if not varies.any():
        return np.zeros(len(Y))
    scale = np.where(varies, span, 1.0)
    gaps = np.zeros_like(sorted_Y)
    gaps[1:-1] = (sorted_Y[2:] - sorted_Y[:-2]) / scale
    if space == "objective":
        gaps[0], gaps[-1] = 1.0, 0.0
    else:
        gaps[0] = 2.0 * (sorted_Y[1] - sorted_Y[0]) / scale
        gaps[-1] = 2.0 * (sorted_Y[-1] - sorted_Y[-2]) / scale
    per_row = np.zeros_like(gaps)
    np.put_along_axis(per_row, order, gaps, axis=0)
    return per_row[:, varies].mean(axis=1)


def special_crowding_distance(F: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The special crowding distance (SCD) of MO_Ring_PSO_SCD (Yue, Qu & Liang, 2017).

    For the rows of one front, a crowding value in decision space (``X``) and one in objective
    space (``F``, minimisation), each by :func:`space_crowding`. A row less crowded than the
    front's mean in either space gets the larger of its two values, any other row the smaller
    (rows diverse in either space are kept). One or two rows: every row gets ``inf``.
    """
    n = len(F)
    if n <= 2:
        return np.full(n, np.inf)
    decision, objective = space_crowding(X, "decision"), space_crowding(F, "objective")
    spread = (decision > decision.mean()) | (objective > objective.mean())
    return np.where(spread, np.maximum(decision, objective), np.minimum(decision, objective))


CROWDING_MEASURES: dict[str, CrowdingMeasure | None] = {
    "objective": None,
    "decision-objective": special_crowding_distance,
}


def crowding(F: np.ndarray, X: np.ndarray | None, measure: CrowdingMeasure | None) -> np.ndarray:
    """``measure(F, X)``, or NSGA-II's crowding distance of ``F`` when ``measure`` is None."""
    if measure is None:
        return crowding_distance(F)
    assert X is not None, "a crowding measure needs the positions X"
    return measure(F, X)


def truncate_by_crowding(
    F: np.ndarray,
    capacity: float,
    X: np.ndarray | None = None,
    measure: CrowdingMeasure | None = None,
) -> np.ndarray:
    """Indices (in order) of the rows kept after removing, one at a time, the most crowded row.

    Crowding is ``measure(F, X)`` (default: NSGA-II's crowding distance of ``F``), recomputed
    after every removal; ties go to the earliest row.
    """
    kept = np.arange(len(F))
    while len(kept) > capacity:
        rows_X = None if X is None else X[kept]
        kept = np.delete(kept, np.argmin(crowding(F[kept], rows_X, measure)))
    return kept
