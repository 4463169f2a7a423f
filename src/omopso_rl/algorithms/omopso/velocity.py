"""OMOPSO's velocity update, composed at setup from one small component per variant choice.

``v ← limit(constrict(w·v + c1·r1·(pBest − x) + c2·r2·(L − x)))``: the inertia ``w`` (a
falling schedule or a uniform draw), each coefficient ``c1``, ``c2`` (a constant, a uniform
draw, or a draw from a range that moves over the run), the constriction (SMPSO's χ or none)
and the velocity limit (a fraction of the bounds' range or none) are each chosen once by
:func:`velocity_rule`; the update itself never looks at the settings. Every component draws
from the generator it is given, in the order above (inertia, c1, c2, then ``r1``, ``r2``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from .operators import (
    clamp_velocity,
    coefficient_schedule,
    constriction_coefficient,
    elitist_share_at,
    inertia_schedule,
    update_velocity,
)
from .parameters import OMOPSOParameters


class Schedule(Protocol):
    """A value per velocity update: ``(update, planned generations, particles, rng)``."""

    def __call__(
        self, update: int, planned: float, n: int, rng: np.random.Generator
    ) -> float | np.ndarray: ...


@dataclass(frozen=True)
class FallingInertia:
    """``w`` falling linearly from ``start`` (first update) to ``end`` (last), the paper's."""

    start: float
    end: float

    def __call__(self, update: int, planned: float, n: int, rng: np.random.Generator) -> float:
        return inertia_schedule(update, planned - 1, self.start, self.end)


@dataclass(frozen=True)
class Uniform:
    """One draw ``U(low, high)`` per particle and update (classic inertia, a coefficient range)."""

    low: float
    high: float

    def __call__(self, update: int, planned: float, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.low, self.high, size=n)


@dataclass(frozen=True)
class Constant:
    """The same value for every particle and update."""

    value: float

    def __call__(self, update: int, planned: float, n: int, rng: np.random.Generator) -> float:
        return self.value


@dataclass(frozen=True)
class MovingRange:
    """One draw per particle from a range moving linearly from ``start`` to ``end`` (each a
    constant or a range) over the first ``span`` of the run (OMOPSO-RL+'s coefficients)."""

    start: float | tuple[float, float]
    end: float | tuple[float, float]
    span: float

    def __call__(self, update: int, planned: float, n: int, rng: np.random.Generator) -> np.ndarray:
        low, high = coefficient_schedule(self.start, self.end, update, planned - 1, self.span)
        return rng.uniform(low, high, size=n)


def constricted(V: np.ndarray, c1, c2) -> np.ndarray:
    """SMPSO's constriction: ``χ(c1, c2) · v``, one χ per particle (or one for all)."""
    return V * np.reshape(constriction_coefficient(c1, c2), (-1, 1))


def unconstricted(V: np.ndarray, c1, c2) -> np.ndarray:
    return V


@dataclass(frozen=True)
class VelocityLimit:
    """``|v|`` at most ``fraction`` of the bounds' range per variable (SMPSO: a half)."""

    fraction: float
    xl: np.ndarray
    xu: np.ndarray

    def __call__(self, V: np.ndarray) -> np.ndarray:
        return clamp_velocity(V, self.xl, self.xu, self.fraction)


def unlimited(V: np.ndarray) -> np.ndarray:
    return V


@dataclass(frozen=True)
class VelocityRule:
    """The velocity update of one configuration (see the module)."""

    inertia: Schedule
    c1: Schedule
    c2: Schedule
    constrict: Callable[[np.ndarray, object, object], np.ndarray]
    limit: Callable[[np.ndarray], np.ndarray]
    random_per_dimension: bool

    def __call__(
        self,
        V: np.ndarray,
        X: np.ndarray,
        personal_best: np.ndarray,
        leader: np.ndarray,
        update: int,
        planned: float,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The new velocities of velocity update ``update`` of ``planned`` generations."""
        n = len(X)
        inertia = self.inertia(update, planned, n, rng)
        c1 = self.c1(update, planned, n, rng)
        c2 = self.c2(update, planned, n, rng)
        V = update_velocity(
            V, X, personal_best, leader, inertia, c1, c2, rng, self.random_per_dimension
        )
        return self.limit(self.constrict(V, c1, c2))


@dataclass(frozen=True)
class BareBones:
    """Kennedy's bare-bones move (2003), as multi-objective swarms use it (Zhang, Gong & Ding
    2012): each weight of the new position is drawn from ``N((pBest + L) / 2, |pBest − L|)``,
    so that the draws close in as personal bests and leaders agree; returned as the step from
    ``x`` (the "velocity"), which no later move reads."""

    def __call__(
        self,
        V: np.ndarray,
        X: np.ndarray,
        personal_best: np.ndarray,
        leader: np.ndarray,
        update: int,
        planned: float,
        rng: np.random.Generator,
    ) -> np.ndarray:
        best, leader = np.asarray(personal_best, dtype=float), np.asarray(leader, dtype=float)
        centre, spread = (best + leader) / 2, np.abs(best - leader)
        return centre + spread * rng.standard_normal(X.shape) - X


@dataclass(frozen=True)
class Hybrid:
    """Per particle or per weight, the bare-bones draw with probability ``share``, else the
    velocity rule; or by slot, the bare-bones draw for the first ``slots`` particles (the
    elitist ones) and the velocity rule for the others. The step taken is the velocity the
    next velocity move starts from. Both moves are drawn for every particle, then the choice
    (so the draws do not depend on it)."""

    velocity: VelocityRule
    share: float
    choice: str
    elitist_share: float = 1.0
    elitist_share_end: float | None = None
    elitist_share_span: float = 1.0

    def __call__(
        self,
        V: np.ndarray,
        X: np.ndarray,
        personal_best: np.ndarray,
        leader: np.ndarray,
        update: int,
        planned: float,
        rng: np.random.Generator,
    ) -> np.ndarray:
        drawn = BareBones()(V, X, personal_best, leader, update, planned, rng)
        moved = self.velocity(V, X, personal_best, leader, update, planned, rng)
        if self.choice == "slots":
            elitist = elitist_share_at(
                self.elitist_share, self.elitist_share_end, self.elitist_share_span, update, planned
            )
            bare = np.arange(len(X))[:, None] < round(elitist * len(X))
        else:
            shape = X.shape if self.choice == "weight" else (len(X), 1)
            bare = rng.random(shape) < self.share
        return np.where(bare, drawn, moved)


def _coefficient(value, end, span: float) -> Schedule:
    # np.isscalar's stub narrows to numpy's scalar types, never to a float: hence the casts
    if end is not None:
        return MovingRange(value, end, span)
    if np.isscalar(value):
        return Constant(float(cast(float, value)))
    return Uniform(*cast(tuple[float, float], value))


def move_rule(
    params: OMOPSOParameters, xl: np.ndarray, xu: np.ndarray
) -> VelocityRule | BareBones | Hybrid:
    """The move of ``params``: the velocity update, the bare-bones draw, or a mix of both."""
    if params.move == "bare-bones":
        return BareBones()
    rule = velocity_rule(params, xl, xu)
    if params.move == "hybrid":
        return Hybrid(
            rule,
            params.bare_bones_share,
            params.hybrid_choice,
            params.elitist_share,
            params.elitist_share_end,
            params.elitist_share_span,
        )
    return rule


def velocity_rule(params: OMOPSOParameters, xl: np.ndarray, xu: np.ndarray) -> VelocityRule:
    """The components of ``params``' velocity update, chosen once."""
    start, end = params.inertia
    inertia: Schedule = (
        FallingInertia(start, end) if params.inertia_rule == "schedule" else Uniform(start, end)
    )
    span = params.acceleration_span
    return VelocityRule(
        inertia=inertia,
        c1=_coefficient(params.c1, params.acceleration_end, span),
        c2=_coefficient(params.c2, params.acceleration_end, span),
        constrict=constricted if params.constriction else unconstricted,
        limit=(
            unlimited
            if params.velocity_limit is None
            else VelocityLimit(params.velocity_limit, xl, xu)
        ),
        random_per_dimension=params.random_per_dimension,
    )
