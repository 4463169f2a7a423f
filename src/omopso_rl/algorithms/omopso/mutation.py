"""OMOPSO's turbulence (mutation) of the moved swarm, one component per scheme, chosen at setup.

``"polynomial"`` (the paper's and OMOPSO-RL+'s): Deb's polynomial mutation on ``mutated_share``
of the particles, evenly spread. ``"thirds"`` (the classic variant, jMetal's): non-uniform
mutation on the particles ``i % 3 == 0``, uniform on ``i % 3 == 1``, none on ``i % 3 == 2``.
A component is called as ``mutate(X, update, planned, rng)`` and may change ``X`` in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .operators import (
    mutated_particles,
    mutation_thirds,
    non_uniform_mutation,
    polynomial_mutation,
    uniform_mutation,
)
from .parameters import OMOPSOParameters


class Mutation(Protocol):
    def __call__(
        self, X: np.ndarray, update: int, planned: float, rng: np.random.Generator
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class PolynomialMutation:
    """Polynomial mutation of ``share`` of the swarm (all of it in the paper)."""

    xl: np.ndarray
    xu: np.ndarray
    probability: float
    distribution_index: float
    share: float

    def __call__(
        self, X: np.ndarray, update: int, planned: float, rng: np.random.Generator
    ) -> np.ndarray:
        chosen = mutated_particles(len(X), self.share)
        X[chosen] = polynomial_mutation(
            X[chosen], self.xl, self.xu, self.probability, self.distribution_index, rng
        )
        return X


@dataclass(frozen=True)
class ThirdsMutation:
    """jMetal's non-uniform mutation on one third, uniform on another, none on the last."""

    xl: np.ndarray
    xu: np.ndarray
    probability: float
    perturbation: float

    def __call__(
        self, X: np.ndarray, update: int, planned: float, rng: np.random.Generator
    ) -> np.ndarray:
        non_uniform, uniform = mutation_thirds(len(X))
        X[non_uniform] = non_uniform_mutation(
            X[non_uniform],
            self.xl,
            self.xu,
            self.probability,
            self.perturbation,
            update,
            planned,
            rng,
        )
        X[uniform] = uniform_mutation(
            X[uniform], self.xl, self.xu, self.probability, self.perturbation, rng
        )
        return X


def mutation_of(
    params: OMOPSOParameters, xl: np.ndarray, xu: np.ndarray, probability: float
) -> Mutation:
    """The mutation of ``params`` with the per-variable ``probability`` resolved."""
    if params.mutation == "thirds":
        return ThirdsMutation(xl, xu, probability, params.perturbation)
    return PolynomialMutation(xl, xu, probability, params.distribution_index, params.mutated_share)
