"""Local search around ε-archive members, inside OMOPSO's evaluation budget (OMOPSO-RL+).

Every generation a fixed number of the generation's evaluations goes to local steps instead of
swarm particles, so a run costs what the paper's OMOPSO-RL costs. The steps are offered to the
leaders and the ε-archive like any evaluated particle.

``"gaussian"``: a (1+1)-style step per chosen member, as in the (1+1)-MO-CMA-ES without its
covariance (Igel, Hansen & Roth 2007; Voß, Hansen & Igel 2010): the member (chosen by binary
tournament on the archive's crowding) gets one child ``x + σ·(xu − xl)·N(0, I)``, clipped to
the bounds. Each member carries its own step size ``σ`` (a fraction of the bounds' range),
adapted by the 1/5 success rule: a child that dominates its parent multiplies the parent's ``σ``
by ``SUCCESS_FACTOR``, any other child divides it by ``SUCCESS_FACTOR ** (1/4)``, so that
``σ`` stays put when one step in five succeeds; the child inherits the updated ``σ``.

``"es"``: evolution-strategy gradient steps along a scalarisation of the objectives, with
antithetic pairs evaluated together (:class:`EvolutionStrategyStep`).
"""

from __future__ import annotations

import numpy as np
from pymoo.core.population import Population

from ...core.dominance import dominates, sanitize_objectives
from .operators import binary_tournament

LOCAL_SEARCHES = ("none", "gaussian", "es")
SUCCESS_FACTOR = 1.5
SIGMA_RANGE = (1e-4, 0.5)  # σ is kept inside this range (fractions of the bounds' range)


class GaussianStep:
    """One Gaussian child per chosen archive member, per-member step sizes (see module)."""

    def __init__(self, sigma: float, xl: np.ndarray, xu: np.ndarray) -> None:
        self.sigma = float(sigma)
        self.xl, self.xu = xl, xu
        self._parents: Population | None = None

    def _sigma_of(self, members: Population) -> np.ndarray:
        values = members.get("sigma")
        return np.array([self.sigma if v is None else float(v) for v in values])

    def propose(
        self, archive: Population, crowding: np.ndarray, n: int, rng: np.random.Generator
    ) -> np.ndarray:
        """Positions of ``n`` children of archive members chosen by crowding tournament."""
        self._parents = archive[binary_tournament(crowding, n, rng)]
        X = self._parents.get("X").reshape(n, -1).astype(float)
        sigma = self._sigma_of(self._parents)[:, None] * (self.xu - self.xl)
        return np.clip(X + sigma * rng.standard_normal(X.shape), self.xl, self.xu)

    def absorb(self, children: Population) -> None:
        """Adapt the step sizes from the evaluated children of the last :meth:`propose`."""
        parents, self._parents = self._parents, None
        assert parents is not None, "absorb follows propose"
        n_obj = len(np.atleast_1d(parents[0].get("F")))
        parent_F = sanitize_objectives(parents.get("F").reshape(len(parents), n_obj))
        child_F = sanitize_objectives(children.get("F").reshape(len(children), n_obj))
        success = dominates(child_F, parent_F)
        low, high = SIGMA_RANGE
        for parent, child, won in zip(parents, children, success, strict=True):
            sigma = self._sigma_of(Population.create(parent))[0]
            factor = SUCCESS_FACTOR if won else SUCCESS_FACTOR**-0.25
            sigma = min(max(sigma * factor, low), high)
            parent.set("sigma", sigma)
            child.set("sigma", sigma)


class EvolutionStrategyStep:
    """Evolution-strategy gradient steps along a scalarisation, in chains (see module).

    A chain starts at the archive member that is best on a weighted sum of the archive's
    normalised objectives, the weights cycling through each objective alone and then all of
    them equally. Every generation it evaluates ``n // 2`` antithetic pairs ``θ ± ν·δ``
    (``δ ~ N(0, I)``, ``ν`` = ``sigma`` × the bounds' range), all in the same evaluation call
    (so both members of a pair meet the same episodes), and moves ``θ`` by
    ``ν / (m·σ_R) · Σ (s⁺ − s⁻)·δ`` (Mania et al.'s basic random search; ``σ_R`` the standard
    deviation of the 2m scalarised returns ``s``). After ``CHAIN_STEPS`` steps a chain starts
    over with the next weights. Every evaluated pair member is offered to the archive.
    """

    CHAIN_STEPS = 5

    def __init__(self, sigma: float, xl: np.ndarray, xu: np.ndarray) -> None:
        self.noise = float(sigma) * (xu - xl)
        self.xl, self.xu = xl, xu
        self.center: np.ndarray | None = None
        self.weights: np.ndarray | None = None
        self.steps_left = 0
        self.chains = 0
        self._directions: np.ndarray | None = None
        self._scale: tuple[np.ndarray, np.ndarray] | None = None

    def _start_chain(self, members: Population) -> None:
        F = members.get("F").reshape(len(members), -1).astype(float)
        n_obj = F.shape[1]
        choice = self.chains % (n_obj + 1)
        self.weights = np.eye(n_obj)[choice] if choice < n_obj else np.full(n_obj, 1.0 / n_obj)
        self.chains += 1
        low, high = self._bounds(F)
        scores = ((sanitize_objectives(F) - low) / (high - low)) @ self.weights
        self.center = members.get("X").reshape(len(members), -1)[np.argmin(scores)].astype(float)
        self.steps_left = self.CHAIN_STEPS

    @staticmethod
    def _bounds(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        finite = F[np.isfinite(F).all(axis=1)]
        if not len(finite):
            return np.zeros(F.shape[1]), np.ones(F.shape[1])
        low, high = finite.min(axis=0), finite.max(axis=0)
        return low, np.where(high > low, high, low + 1.0)

    def propose(
        self, archive: Population, crowding: np.ndarray, n: int, rng: np.random.Generator
    ) -> np.ndarray:
        """``n // 2`` antithetic pairs around the chain's point (and one Gaussian child of it
        when ``n`` is odd), after starting a new chain if the last one is done."""
        if self.steps_left <= 0 or self.center is None:
            self._start_chain(archive)
        assert self.center is not None  # set by _start_chain
        F = archive.get("F").reshape(len(archive), -1).astype(float)
        self._scale = self._bounds(F)
        pairs = n // 2
        self._directions = rng.standard_normal((pairs, len(self.center)))
        step = self.noise * self._directions
        rows = [self.center + step, self.center - step]
        if n % 2:
            rows.append(self.center + self.noise * rng.standard_normal((1, len(self.center))))
        return np.clip(np.concatenate(rows), self.xl, self.xu)

    def absorb(self, children: Population) -> None:
        """One gradient step of the chain from the evaluated pairs."""
        assert self._directions is not None and self._scale is not None, "absorb follows propose"
        assert self.center is not None and self.weights is not None
        pairs = len(self._directions)
        F = children.get("F").reshape(len(children), -1).astype(float)[: 2 * pairs]
        low, high = self._scale
        scores = -(((F - low) / (high - low)) @ self.weights)  # higher is better
        bad = ~np.isfinite(scores)
        if bad.all():
            scores = np.zeros_like(scores)
        elif bad.any():
            scores[bad] = scores[~bad].min() - 1.0
        spread = scores.std()
        if pairs and spread > 0:
            difference = scores[:pairs] - scores[pairs:]
            gradient = difference @ self._directions / (pairs * spread)
            self.center = np.clip(self.center + self.noise * gradient, self.xl, self.xu)
        self.steps_left -= 1
