"""The particle-swarm operators of OMOPSO, each vectorised over the whole swarm.

Positions ``X`` and velocities ``V`` are arrays of shape ``(n_particles, n_var)``; ``xl`` and
``xu`` are the bounds (scalars or one value per variable). Every random draw comes from the
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from ...core.dominance import dominates

BOUNDARY_RULES = ("reverse", "zero")


def _bounds(X: np.ndarray, xl, xu) -> tuple[np.ndarray, np.ndarray]:
    shape = np.shape(X)[-1:]
    return (
        np.broadcast_to(np.asarray(xl, dtype=float), shape),
        np.broadcast_to(np.asarray(xu, dtype=float), shape),
    )


def polynomial_mutation(
    X: np.ndarray,
    xl,
    xu,
    probability: float,
    eta: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Deb's bounded polynomial mutation: each variable mutates with ``probability``.

    The step is drawn from a polynomial distribution with index ``eta`` (larger = smaller steps)
    that shrinks towards each bound, so the result always stays within ``[xl, xu]``.
    """
    X = np.asarray(X, dtype=float)
    xl, xu = _bounds(X, xl, xu)
    span = xu - xl
    safe_span = np.where(span > 0, span, 1.0)
    mutate = rng.random(X.shape) < probability
    u = rng.random(X.shape)
    power = 1.0 / (eta + 1.0)
    below = u <= 0.5
    # distance to the bound in the direction of the step, as a fraction of the range
    room = np.where(below, (X - xl) / safe_span, (xu - X) / safe_span)
    spread = (1.0 - room) ** (eta + 1.0)
    with np.errstate(invalid="ignore"):
        step = np.where(
            below,
            (2.0 * u + (1.0 - 2.0 * u) * spread) ** power - 1.0,
            1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * spread) ** power,
        )
    mutated = np.where(mutate & (span > 0), X + step * span, X)
    return np.clip(mutated, xl, xu)


def uniform_mutation(
    X: np.ndarray,
    xl,
    xu,
    probability: float,
    perturbation: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """jMetal's uniform mutation: add ``U(-p/2, p/2) × range`` (``p`` = ``perturbation``), clip."""
    X = np.asarray(X, dtype=float)
    xl, xu = _bounds(X, xl, xu)
    mutate = rng.random(X.shape) < probability
    step = (rng.random(X.shape) - 0.5) * perturbation * (xu - xl)
    return np.clip(np.where(mutate, X + step, X), xl, xu)


def non_uniform_mutation(
    X: np.ndarray,
    xl,
    xu,
    probability: float,
    perturbation: float,
    iteration: float,
    max_iterations: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """jMetal's (Michalewicz's) non-uniform mutation, whose steps shrink over the run.

    A mutated variable moves towards its upper or lower bound (a fair coin) by the fraction
    ``1 - u ** ((1 - t/T) ** b)`` of the distance to it, ``t/T`` = ``iteration / max_iterations``
    (capped at 1), ``b`` = ``perturbation``, ``u ~ U(0, 1)``.
    """
    X = np.asarray(X, dtype=float)
    xl, xu = _bounds(X, xl, xu)
    mutate = rng.random(X.shape) < probability
    towards_upper = rng.random(X.shape) <= 0.5
    distance = np.where(towards_upper, xu - X, xl - X)
    progress = min(max(iteration / max_iterations, 0.0), 1.0)
    fraction = 1.0 - rng.random(X.shape) ** ((1.0 - progress) ** perturbation)
    return np.clip(np.where(mutate, X + fraction * distance, X), xl, xu)


def schedule_fraction(generation: float, n_generations: float, span: float = 1.0) -> float:
    """How far a linear schedule over the first ``span`` of the run is at ``generation``: 0 at
    generation 1, 1 from ``span × n_generations``; 0 throughout a run of one generation."""
    if not n_generations > 1:
        return 0.0
    return min(max((generation - 1) / ((n_generations - 1) * span), 0.0), 1.0)


def inertia_schedule(
    generation: float, n_generations: float, start: float = 0.5, end: float = 0.1
) -> float:
    """Inertia weight falling linearly from ``start`` (generation 1) to ``end`` (the last).

    ``generation`` counts velocity updates from 1 to ``n_generations``; outside that range the
    weight stays at the nearer end, and a run of one generation uses ``start``.
    """
    return float(start + (end - start) * schedule_fraction(generation, n_generations))


def elitist_share_at(
    start: float, end: float | None, span: float, update: float, planned: float
) -> float:
    """The elitist share of velocity update ``update`` of ``planned`` generations: ``start``
    throughout if ``end`` is None, else moving linearly from ``start`` (the first update) to
    ``end``, reached at ``span`` of the run and kept after."""
    if end is None:
        return start
    return float(start + (end - start) * schedule_fraction(update, planned - 1, span))


def update_velocity(
    V: np.ndarray,
    X: np.ndarray,
    personal_best: np.ndarray,
    leader: np.ndarray,
    inertia,
    c1,
    c2,
    rng: np.random.Generator,
    random_per_dimension: bool = False,
) -> np.ndarray:
    """``v = w·v + c1·r1·(pBest − x) + c2·r2·(L − x)`` with ``r1, r2 ~ U(0, 1)``.

    ``inertia``, ``c1`` and ``c2`` are scalars or one value per particle. ``r1`` and ``r2`` are
    one number per particle, or one per particle and variable if ``random_per_dimension``.
    """
    V, X = np.asarray(V, dtype=float), np.asarray(X, dtype=float)
    n = len(X)
    shape = X.shape if random_per_dimension else (n, 1)
    r1, r2 = rng.random(shape), rng.random(shape)

    def per_particle(value) -> np.ndarray:
        value = np.asarray(value, dtype=float)
        return value.reshape(n, 1) if value.ndim == 1 else value

    return (
        per_particle(inertia) * V
        + per_particle(c1) * r1 * (np.asarray(personal_best, dtype=float) - X)
        + per_particle(c2) * r2 * (np.asarray(leader, dtype=float) - X)
    )


def confine_to_bounds(
    X: np.ndarray, V: np.ndarray, xl, xu, rule: str = "reverse"
) -> tuple[np.ndarray, np.ndarray]:
    """Clip positions to the bounds; the velocity component that crossed one is reversed
    (``rule="reverse"``, jMetal's ×−1) or set to zero (``rule="zero"``)."""
    if rule not in BOUNDARY_RULES:
        raise ValueError(f"unknown boundary rule {rule!r}; choose from {BOUNDARY_RULES}")
    X, V = np.asarray(X, dtype=float), np.asarray(V, dtype=float)
    xl, xu = _bounds(X, xl, xu)
    outside = (X < xl) | (X > xu)
    V = np.where(outside, -V if rule == "reverse" else 0.0, V)
    return np.clip(X, xl, xu), V


def update_personal_best(F_new: np.ndarray, F_best: np.ndarray) -> np.ndarray:
    """Mask of particles whose pBest moves to the new position: unless the pBest dominates it.

    That is, the new position dominates the pBest, or neither dominates the other. Rows with a
    non-finite objective should be passed through :func:`archive.sanitize_objectives` first.
    """
    return ~dominates(F_best, F_new)


def binary_tournament(crowding: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` winners of binary tournaments between two distinct random rows; larger crowding
    distance wins, ties go to the first drawn. With a single row every tournament returns it."""
    crowding = np.asarray(crowding, dtype=float)
    size = len(crowding)
    if size == 0:
        raise ValueError("binary tournament over an empty set")
    if size == 1:
        return np.zeros(n, dtype=int)
    first = rng.integers(size, size=n)
    second = (first + 1 + rng.integers(size - 1, size=n)) % size
    return np.where(crowding[first] >= crowding[second], first, second)


def mutation_thirds(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the particles OMOPSO mutates non-uniformly (index ``i % 3 == 0``) and uniformly
    (``i % 3 == 1``); the third group (``i % 3 == 2``) is left unmutated, as in jMetal."""
    index = np.arange(n) % 3
    return index == 0, index == 1


def constriction_coefficient(c1, c2) -> np.ndarray:
    """SMPSO's constriction factor χ (Nebro et al. 2009) as jMetal computes it, per particle.

    ``χ = 2 / (2 − φ − sqrt(φ² − 4φ))`` for ``φ = c1 + c2 > 4``, else 1. Note the sign: for
    ``φ > 4`` this χ is negative (Clerc and Kennedy's factor is its absolute value), so the
    velocity is reversed as well as damped. That is the rule jMetal's SMPSO runs, and the one
    that solves ZDT4; with ``|χ|`` ZDT4 stays unsolved (docs/algorithm.md).
    """
    phi = np.asarray(c1, dtype=float) + np.asarray(c2, dtype=float)
    root = np.sqrt(np.maximum(phi * phi - 4.0 * phi, 0.0))
    return np.where(phi > 4.0, 2.0 / (2.0 - phi - root), 1.0)


def coefficient_schedule(
    start: float | tuple[float, float],
    end: float | tuple[float, float],
    generation: float,
    n_generations: float,
    span: float = 1.0,
) -> tuple[float, float]:
    """The ``(low, high)`` of an acceleration coefficient moving linearly from ``start`` to
    ``end`` (each a constant or a ``(low, high)`` range) over the first ``span`` of the run.

    ``generation`` counts velocity updates from 1 to ``n_generations``, as in
    :func:`inertia_schedule` (a run of one update stays at ``start``); a time-varying
    coefficient in the manner of Ratnaweera et al. (2004), here between two ranges.
    """
    # np.isscalar's stub narrows to numpy's scalar types, never to a float: hence the casts
    start_low, start_high = cast(
        tuple[float, float], (start, start) if np.isscalar(start) else start
    )
    end_low, end_high = cast(tuple[float, float], (end, end) if np.isscalar(end) else end)
    fraction = schedule_fraction(generation, n_generations, span)
    low = start_low + (end_low - start_low) * fraction
    high = start_high + (end_high - start_high) * fraction
    return float(low), float(high)


def clamp_velocity(V: np.ndarray, xl, xu, fraction: float = 0.5) -> np.ndarray:
    """Velocities limited to ``±fraction × (xu − xl)`` per variable (SMPSO: half the range)."""
    V = np.asarray(V, dtype=float)
    xl, xu = _bounds(V, xl, xu)
    limit = fraction * (xu - xl)
    return np.clip(V, -limit, limit)


def mutated_particles(n: int, share: float) -> np.ndarray:
    """Mask of the particles mutated in a generation: ``share`` of the swarm, evenly spread
    over the indices (all for 1, every sixth for 1/6 as in SMPSO, none for 0)."""
    index = np.arange(n)
    return np.floor((index + 1) * share + 1e-9) - np.floor(index * share + 1e-9) >= 1
