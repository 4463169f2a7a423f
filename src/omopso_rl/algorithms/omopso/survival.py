"""Which particles make the next swarm, and how their personal bests move, chosen at setup.

``"generational"`` (Algorithm 1 of the paper): every particle moves to its new position,
whatever it is worth. ``"elitist"`` (OMOPSO-BB): the old swarm and the moved particles compete,
and the best ``swarm_size`` of the two by non-dominated rank, then crowding distance, go on
(the (μ + λ) selection of NSGA-II, CMOPSO's environmental selection); a surviving old particle
keeps its position, velocity and personal best, a surviving moved one carries its own. With an
``elitist_share`` below 1 only the first slots of the swarm are elitist (the best of their old
and moved particles go on) and every other slot takes its moved particle, as generational
survival does (OMOPSO-H: an elitist bare-bones swarm beside a generational velocity one). The
personal best of a moved particle is replaced unless it dominates the new position (the
paper's rule) or only when the new position dominates it (``"dominance"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pymoo.core.population import Population

from ...core.dominance import dominates, elitist_survivors, sanitize_objectives
from .archive import objectives
from .operators import update_personal_best


@dataclass
class Swarm:
    """The swarm between generations: positions with their returns, velocities, pBests."""

    particles: Population
    velocity: np.ndarray
    personal_best: Population


def replaced_personal_bests(rule: str, moved: Population, best: Population, n_obj: int):
    """Mask of the moved particles whose pBest becomes their new position under ``rule``."""
    new = sanitize_objectives(objectives(moved, n_obj))
    old = sanitize_objectives(objectives(best, n_obj))
    if rule == "dominance":
        return dominates(new, old)
    return update_personal_best(new, old)


class Survival(Protocol):
    def __call__(
        self, old: Swarm, moved: Swarm, n_obj: int, share: float | None = None
    ) -> tuple[Swarm, dict[str, float]]:
        """The next swarm from the old one and the moved particles (whose ``personal_best`` is
        still the old swarm's), and what happened (shares of the swarm); ``share``, where
        given, is this generation's elitist share (``elitist_share_end``)."""
        ...


@dataclass(frozen=True)
class Generational:
    """Every particle moves (Algorithm 1)."""

    rule: str

    def __call__(
        self, old: Swarm, moved: Swarm, n_obj: int, share: float | None = None
    ) -> tuple[Swarm, dict[str, float]]:
        best = moved.personal_best
        replace = replaced_personal_bests(self.rule, moved.particles, best, n_obj)
        best[replace] = moved.particles[replace]
        stats = {"personal_best_replaced": float(np.mean(replace)), "moved_kept": 1.0}
        return Swarm(moved.particles, moved.velocity, best), stats


@dataclass(frozen=True)
class Elitist:
    """The best of the old swarm and the moved particles go on (see the module)."""

    rule: str
    share: float = 1.0

    def __call__(
        self, old: Swarm, moved: Swarm, n_obj: int, share: float | None = None
    ) -> tuple[Swarm, dict[str, float]]:
        n = len(old.particles)
        best = moved.personal_best.copy()
        replace = replaced_personal_bests(self.rule, moved.particles, best, n_obj)
        best[replace] = moved.particles[replace]
        k = round((self.share if share is None else share) * n)
        both = Population.merge(old.particles[:k], moved.particles[:k])
        keep = elitist_survivors(sanitize_objectives(objectives(both, n_obj)), k)
        # the first k slots: the best k of the old and moved particles in them; every other
        # slot takes its moved particle (index k + i of the pool below is moved particle i)
        keep = np.concatenate([keep, k + np.arange(k, n)])
        both = Population.merge(both, moved.particles[k:])
        pool = Swarm(
            both,
            np.concatenate([old.velocity[:k], moved.velocity]),
            Population.merge(old.personal_best[:k], best),
        )
        stats = {
            "personal_best_replaced": float(np.mean(replace)),
            "moved_kept": float(np.mean(keep >= k)),
        }
        return Swarm(pool.particles[keep], pool.velocity[keep], pool.personal_best[keep]), stats


def survival_of(survival: str, rule: str, elitist_share: float = 1.0) -> Survival:
    """The survival component of the settings ``survival``, ``personal_best_rule`` and
    ``elitist_share``."""
    return Elitist(rule, elitist_share) if survival == "elitist" else Generational(rule)
