"""Pareto dominance, crowding distance, the ε-archive and the leaders of OMOPSO.

Everything works on objective arrays ``F`` of shape ``(n, m)`` in pymoo's sense (minimisation).
The archive updates return *indices* into the rows they were given, so that the caller can carry
whatever goes with each row (a pymoo ``Individual``, a weight vector) without copying it.

A row holding a NaN or an infinity is a failed evaluation; :func:`sanitize_objectives` makes it
``+inf`` in every objective, the worst in every comparison, and the ε-archive never admits it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import cast

import numpy as np

EPSILON_RULES = ("box", "additive")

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


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of ``F`` that no other row dominates."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return np.zeros(0, dtype=bool)
    return cast(np.ndarray, ~dominance_matrix(F).any(axis=0))  # an axis reduction (see above)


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


def epsilon_dominates(a: np.ndarray, b: np.ndarray, epsilon: float | np.ndarray) -> np.ndarray:
    """Additive ε-dominance (minimisation): ``a - ε <= b`` in every objective.

    ``epsilon`` is a scalar or one value per objective; broadcast over leading axes.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.all(a - np.asarray(epsilon, dtype=float) <= b, axis=-1)


def epsilon_boxes(F: np.ndarray, epsilon: float | np.ndarray) -> np.ndarray:
    """The ε-grid box of each row: ``floor(F / ε)``; where ``ε`` is 0 the value itself."""
    F = np.asarray(F, dtype=float)
    epsilon = np.broadcast_to(np.asarray(epsilon, dtype=float), F.shape[-1:])
    gridded = epsilon > 0
    return np.where(gridded, np.floor(F / np.where(gridded, epsilon, 1.0)), F)


def box_epsilon_dominates(a: np.ndarray, b: np.ndarray, epsilon: float | np.ndarray) -> np.ndarray:
    """Box ε-dominance (Laumanns et al. 2002, as jMetal's ε-archive uses it).

    ``a`` box-dominates ``b`` when ``a``'s ε-box Pareto-dominates ``b``'s, or when both share a
    box and ``a`` is strictly nearer its lower corner. Broadcast over leading axes.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    box_a, box_b = epsilon_boxes(a, epsilon), epsilon_boxes(b, epsilon)
    same_box = np.all(box_a == box_b, axis=-1)
    return dominates(box_a, box_b) | (
        same_box & (_corner_distance(a, box_a, epsilon) < _corner_distance(b, box_b, epsilon))
    )


def _corner_distance(F: np.ndarray, boxes: np.ndarray, epsilon: float | np.ndarray) -> np.ndarray:
    """Squared distance of each row to the lower corner of its box."""
    epsilon = np.broadcast_to(np.asarray(epsilon, dtype=float), F.shape[-1:])
    corner = np.where(epsilon > 0, boxes * epsilon, F)
    return np.sum((F - corner) ** 2, axis=-1)


def auto_epsilon(F: np.ndarray, fraction: float) -> np.ndarray:
    """Per-objective ε = ``fraction`` × the range of the finite rows of ``F`` (zeros if none)."""
    F = np.asarray(F, dtype=float)
    finite = F[np.isfinite(F).all(axis=1)]
    if len(finite) == 0:
        return np.zeros(F.shape[1])
    return fraction * (finite.max(axis=0) - finite.min(axis=0))


def resolve_epsilon(
    epsilon: float | Sequence[float] | str, fraction: float, F: np.ndarray
) -> np.ndarray:
    """The ε vector for one archive update: fixed values, or ``"auto"`` from the range of ``F``."""
    if isinstance(epsilon, str):
        return auto_epsilon(F, fraction)
    return np.broadcast_to(np.asarray(epsilon, dtype=float), (np.shape(F)[1],)).copy()


def update_epsilon_archive(
    archive_F: np.ndarray,
    archive_X: np.ndarray,
    candidate_F: np.ndarray,
    candidate_X: np.ndarray,
    epsilon: float | np.ndarray,
    capacity: float = np.inf,
    rule: str = "box",
    measure: CrowdingMeasure | None = None,
) -> np.ndarray:
    """Offer the candidates, in order, to the ε-archive; indices of the new archive's rows.

    All four arrays are 2-D (``(0, m)`` and ``(0, n_var)`` for an empty archive). The indices point into the rows of ``archive`` followed by those of ``candidates``. A
    candidate enters only if no member ε-dominates it (``rule``: ``"box"`` for box ε-dominance,
    ``"additive"`` for additive ε-dominance) and no member has the same weight vector; members it
    beats leave (under ``"additive"``, the members it Pareto-dominates). Rows with a non-finite
    objective never enter. Over ``capacity``, the most crowded members (by ``measure``, see
    :func:`truncate_by_crowding`) are removed one at a time.
    """
    if rule not in EPSILON_RULES:
        raise ValueError(f"unknown ε-dominance rule {rule!r}; choose from {EPSILON_RULES}")
    F = np.concatenate([np.asarray(archive_F, float), np.asarray(candidate_F, float)])
    X = np.concatenate([np.asarray(archive_X, float), np.asarray(candidate_X, float)])
    finite = np.isfinite(F).all(axis=1)
    members = [i for i in range(len(archive_F)) if finite[i]]
    for candidate in range(len(archive_F), len(F)):
        if not finite[candidate]:
            continue
        member_F, f = F[members], F[candidate]
        if members and np.any(np.all(X[members] == X[candidate], axis=1)):
            continue
        if rule == "box":
            member_boxes, box = epsilon_boxes(member_F, epsilon), epsilon_boxes(f, epsilon)
            same_box = np.all(member_boxes == box, axis=1)
            nearer = _corner_distance(member_F, member_boxes, epsilon) <= _corner_distance(
                f, box, epsilon
            )
            if np.any(dominates(member_boxes, box) | (same_box & nearer)):
                continue  # a tie in the same box goes to the member, as in jMetal
            beaten = dominates(box, member_boxes) | same_box
        else:
            if np.any(epsilon_dominates(member_F, f, epsilon)):
                continue
            beaten = dominates(f, member_F)
        members = [m for m, out in zip(members, np.atleast_1d(beaten), strict=True) if not out]
        members.append(candidate)
    rows = np.asarray(members, dtype=int)
    return rows[truncate_by_crowding(F[rows], capacity, X[rows], measure)]


def update_leaders(
    F: np.ndarray,
    capacity: float,
    X: np.ndarray | None = None,
    measure: CrowdingMeasure | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The leaders among the rows of ``F`` (old leaders and the swarm, stacked).

    Returns ``(leaders, non_dominated_rows)``: the non-dominated rows with distinct objective
    vectors, cut to ``capacity`` by crowding distance, and the same rows before the cut (the
    newly found non-dominated solutions that the ε-archive is offered). Indices are sorted.
    ``measure`` (with the positions ``X``) is the crowding of the cut.
    """
    F = sanitize_objectives(F)
    distinct = first_occurrences(F)
    candidates = distinct[non_dominated(F[distinct])]
    rows_X = None if X is None else np.asarray(X)[candidates]
    kept = truncate_by_crowding(F[candidates], capacity, rows_X, measure)
    return candidates[kept], candidates
