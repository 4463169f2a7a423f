"""CMA-ES for multi-objective policy search: COMO-CMA-ES and one CMA-ES per weighted sum.

Both are pymoo Algorithms written as ask/tell loops over ``cma`` (and ``comocma``), so that the
runner steps them generation by generation like every population algorithm: one generation
evaluates exactly ``pop_size`` candidates, and a run of ``generations`` costs
``(generations + 1) * pop_size`` evaluations, as OMOPSO-RL's does.

Shared settings (docs/algorithm.md):

- every CMA-ES starts at the centre of the bounds, ``x0 = (xl + xu) / 2``, with step size
  ``sigma0 = SIGMA0_FRACTION x (xu - xl)`` per variable (``sigma0`` option: the fraction);
- cma's bound handling (``BoundTransform``) keeps every candidate within the bounds;
- cma's stopping rules are switched off: a run ends on its budget, never earlier;
- every random draw comes from one generator per CMA-ES, derived from the run's seed, never
  from numpy's global state, so that the same seed gives the same front on any number of
  workers;
- the answer (``opt``) is the non-dominated set of every candidate evaluated so far.

``cmaes-ws`` (:class:`WeightedSumCMAES`): ``k`` CMA-ES, the ``i``-th minimising the weighted
sum ``w_i . f_norm`` of the normalised objectives, with ``k`` weight vectors spread evenly on
the simplex (:func:`~omopso_rl.algorithms.baselines.reference_directions`) and the
generation's ``pop_size`` evaluations split evenly between them (``pop_size // k`` each, the
first ``pop_size % k`` one more). Objectives are normalised with the running minimum and
maximum of every evaluation so far (the scale of the returns is unknown beforehand).

``como-cmaes`` (:class:`COMOCMAES`): ``comocma.Sofomore`` with ``k`` kernels, every kernel asked
every generation (``ask("all")``: its incumbent and its offspring, ``k x (1 + lambda)``
evaluations). The reference point is set after the first generation: the nadir of its
evaluations plus 10 % of their range on each objective (10 % of the magnitude, at least 1,
where the range is 0). ``comocma`` is bi-objective here: more objectives are refused.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.util.display.multi import MultiObjectiveOutput

from ..core.dominance import non_dominated_mask
from ..core.errors import UserError
from .baselines import reference_directions
from .options import Range

SIGMA0_FRACTION = 0.2  # initial step size, as a fraction of each variable's bound width
REFERENCE_MARGIN = 0.1  # COMO-CMA-ES: reference point = nadir + 10 % of the range
# cma's stopping rules, off: the study's budget ends a run.
NEVER_STOP = {
    "tolfun": 0.0,
    "tolfunhist": 0.0,
    "tolflatfitness": np.inf,
    "tolx": 0.0,
    "tolstagnation": np.inf,
    "tolxstagnation": False,
    "tolconditioncov": np.inf,
    "tolfacupx": np.inf,
    "tolupsigma": np.inf,
    "maxiter": np.inf,
    "maxfevals": np.inf,
}
QUIET = {"verbose": -9, "verb_log": 0, "verb_disp": 0}

StepFraction = Annotated[float, Range(1e-6, 10.0)]
AtLeastOne = Annotated[int, Range(1, None)]


def split(total: int, parts: int) -> list[int]:
    """``total`` split in ``parts`` near-equal integers, the larger ones first."""
    return [total // parts + (1 if i < total % parts else 0) for i in range(parts)]


class AskTellCMA(Algorithm):
    """A pymoo Algorithm whose generations are ask/tell rounds of CMA-ES instances.

    Subclasses define ``_start`` (build the instances once the problem is known), ``_ask``
    (the generation's candidates, an ``(n, n_var)`` array) and ``_tell(X, F)``.
    """

    def __init__(self, pop_size: int, sigma0: float = SIGMA0_FRACTION, **kwargs) -> None:
        super().__init__(output=MultiObjectiveOutput(), **kwargs)
        self.pop_size = int(pop_size)
        self.sigma0 = float(sigma0)

    def _setup(self, problem, **kwargs) -> None:
        self.xl = np.asarray(problem.xl, dtype=float) * np.ones(problem.n_var)
        self.xu = np.asarray(problem.xu, dtype=float) * np.ones(problem.n_var)
        self._front = Population.empty()
        self._start(problem)

    def _cma_options(self, popsize: int, rng: np.random.Generator) -> dict:
        """Options of one CMA-ES: population, bounds, per-variable steps, its own generator."""
        return {
            **QUIET,
            **NEVER_STOP,
            "popsize": int(popsize),
            "bounds": [self.xl.tolist(), self.xu.tolist()],
            "CMA_stds": (self.xu - self.xl).tolist(),
            "randn": lambda n, d: rng.standard_normal((n, d)),
            "seed": np.nan,  # no global seeding: ``randn`` is the only source of draws
        }

    def _generator(self) -> np.random.Generator:
        return np.random.default_rng(int(self.random_state.integers(2**63)))

    def _generation(self) -> Population:
        X = np.clip(np.asarray(self._ask(), dtype=float), self.xl, self.xu)
        return Population.new("X", X)

    def _initialize_infill(self) -> Population:
        return self._generation()

    def _infill(self) -> Population:
        return self._generation()

    def _initialize_advance(self, infills=None, **kwargs) -> None:
        self._advance(infills=infills)

    def _advance(self, infills=None, **kwargs) -> None:
        self._tell(infills.get("X"), infills.get("F"))
        self.pop = infills
        merged = Population.merge(self._front, infills)
        self._front = merged[non_dominated_mask(merged.get("F"))]

    def _set_optimum(self) -> None:
        self.opt = self._front


class WeightedSumCMAES(AskTellCMA):
    """``n_weights`` CMA-ES, each on one weighted sum of running-min/max normalised objectives."""

    def __init__(self, pop_size: int, n_obj: int, n_weights: int, **kwargs) -> None:
        super().__init__(pop_size, **kwargs)
        self.weights = reference_directions(n_obj, n_weights) if n_weights > 1 else None
        self.n_weights = int(n_weights)
        self.n_obj = int(n_obj)

    def _start(self, problem) -> None:
        import cma

        if self.weights is None:
            self.weights = np.full((1, self.n_obj), 1.0 / self.n_obj)
        self.sizes = split(self.pop_size, self.n_weights)
        self.instances = []
        x0 = (self.xl + self.xu) / 2.0
        for size in self.sizes:
            options = self._cma_options(size, self._generator())
            self.instances.append(cma.CMAEvolutionStrategy(x0, self.sigma0, options))
        self.low = np.full(self.n_obj, np.inf)
        self.high = np.full(self.n_obj, -np.inf)

    def _ask(self) -> np.ndarray:
        self._asked = [np.asarray(es.ask()) for es in self.instances]
        return np.vstack(self._asked)

    def _tell(self, X, F) -> None:
        F = np.asarray(F, dtype=float)
        finite = F[np.isfinite(F).all(axis=1)]
        if len(finite):
            self.low = np.minimum(self.low, finite.min(axis=0))
            self.high = np.maximum(self.high, finite.max(axis=0))
        span = np.where(self.high > self.low, self.high - self.low, 1.0)
        scaled = (F - np.where(np.isfinite(self.low), self.low, 0.0)) / span
        scaled = np.where(np.isfinite(scaled), scaled, np.finfo(float).max / 4)
        start = 0
        assert self.weights is not None  # set by _setup
        for es, asked, w in zip(self.instances, self._asked, self.weights, strict=True):
            values = scaled[start : start + len(asked)] @ w
            es.tell(list(asked), values.tolist())
            start += len(asked)


def reference_point(F: np.ndarray) -> np.ndarray:
    """COMO-CMA-ES's reference point (minimised objectives): the nadir of ``F`` plus a margin."""
    F = np.asarray(F, dtype=float)
    F = F[np.isfinite(F).all(axis=1)]
    nadir, ideal = F.max(axis=0), F.min(axis=0)
    span = nadir - ideal
    flat = np.maximum(np.abs(nadir), 1.0)
    return nadir + REFERENCE_MARGIN * np.where(span > 0, span, flat)


class COMOCMAES(AskTellCMA):
    """comocma's Sofomore (COMO-CMA-ES) with ``n_kernels`` kernels, all asked each generation."""

    def __init__(self, pop_size: int, n_kernels: int, **kwargs) -> None:
        super().__init__(pop_size, **kwargs)
        self.n_kernels = int(n_kernels)

    def _start(self, problem) -> None:
        import comocma
        from comocma.como import CmaKernel

        # each kernel: its incumbent and its offspring are evaluated every generation
        self.sizes = split(self.pop_size - self.n_kernels, self.n_kernels)
        x0, kernels = (self.xl + self.xu) / 2.0, []
        for size in self.sizes:
            kernels.append(CmaKernel(x0, self.sigma0, self._cma_options(size, self._generator())))
        self.moes = comocma.Sofomore(
            kernels,
            reference_point=None,  # set from the first generation (``_tell``)
            opts={"verb_log": 0, "verb_disp": 0, "update_order": lambda i: i},
        )

    def _ask(self) -> np.ndarray:
        self._asked = self.moes.ask("all")
        return np.asarray(self._asked)

    def _tell(self, X, F) -> None:
        F = np.asarray(F, dtype=float)
        if self.moes.reference_point is None:
            self.moes.reference_point = reference_point(F).tolist()
        F = np.where(np.isfinite(F), F, np.finfo(float).max / 4)
        self.moes.tell(self._asked, F.tolist())
        self.moes._active_indices = list(range(len(self.moes)))  # a run ends on its budget


def weighted_sum_count(pop_size: int, n_obj: int) -> int:
    """The default number of weight vectors of ``cmaes-ws``: ``pop_size // 4`` (CMA-ES of about
    four candidates each), at least ``n_obj`` and at most ``pop_size // 2``; one (equal
    weights) where ``pop_size`` is below ``2 n_obj``."""
    count = min(max(n_obj, pop_size // 4), pop_size // 2)
    return count if count >= n_obj else 1


def kernel_count(pop_size: int) -> int:
    """The default number of COMO-CMA-ES kernels: ``pop_size // 5`` (an incumbent and four
    offspring each), at least 2 and at most ``pop_size // 3`` (two offspring each)."""
    return max(1, min(max(2, pop_size // 5), pop_size // 3))


def make_cmaes_ws(
    pop_size: int,
    n_obj: int,
    *,
    sigma0: StepFraction | None = None,
    n_weights: AtLeastOne | None = None,
) -> Algorithm:
    """One CMA-ES per weight vector of a weighted sum, the budget split evenly between them."""
    n_weights = weighted_sum_count(pop_size, n_obj) if n_weights is None else n_weights
    if 2 * n_weights > pop_size:
        raise UserError(
            f"cmaes-ws: n_weights must be at most pop_size / 2 = {pop_size // 2} (two "
            f"candidates per CMA-ES and generation), got {n_weights}"
        )
    if 1 < n_weights < n_obj:
        raise UserError(
            f"cmaes-ws: n_weights must be 1 (equal weights) or at least the {n_obj} objectives, "
            f"got {n_weights}"
        )
    sigma0 = SIGMA0_FRACTION if sigma0 is None else sigma0
    return WeightedSumCMAES(pop_size, n_obj, n_weights, sigma0=sigma0)


def make_como_cmaes(
    pop_size: int,
    n_obj: int,
    *,
    sigma0: StepFraction | None = None,
    n_kernels: AtLeastOne | None = None,
) -> Algorithm:
    """COMO-CMA-ES (bi-objective), ``n_kernels`` kernels sharing the generation's budget."""
    if n_obj != 2:
        raise UserError(f"como-cmaes is bi-objective; this problem has {n_obj} objectives")
    n_kernels = kernel_count(pop_size) if n_kernels is None else n_kernels
    if 3 * n_kernels > pop_size:
        raise UserError(
            f"como-cmaes: n_kernels must be at most pop_size / 3 = {pop_size // 3} (an "
            f"incumbent and two offspring per kernel and generation), got {n_kernels}"
        )
    sigma0 = SIGMA0_FRACTION if sigma0 is None else sigma0
    return COMOCMAES(pop_size, n_kernels, sigma0=sigma0)
