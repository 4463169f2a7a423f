"""The ε-archive and the leaders of OMOPSO: ε-dominance (box or additive), the archive's and
the leaders' updates on objective arrays (minimisation).

The updates return *indices* into the rows they were given, so that the caller can carry
whatever goes with each row (a pymoo ``Individual``, a weight vector) without copying it; the
ε-archive never admits a row that :func:`~omopso_rl.core.dominance.sanitize_objectives` made
``+inf``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...core.dominance import (
    CrowdingMeasure,
    dominates,
    first_occurrences,
    non_dominated_mask,
    sanitize_objectives,
    truncate_by_crowding,
)

EPSILON_RULES = ("box", "additive")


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
    candidates = distinct[non_dominated_mask(F[distinct])]
    rows_X = None if X is None else np.asarray(X)[candidates]
    kept = truncate_by_crowding(F[candidates], capacity, rows_X, measure)
    return candidates[kept], candidates
