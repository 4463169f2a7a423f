"""pymoo's other particle swarms for multi-objective search: MOPSO-CD and CMOPSO.

Both factories take ``(pop_size, n_obj, **options)`` like every population algorithm, and both
evaluate ``pop_size`` particles per generation, so that a run of ``generations`` costs
``(generations + 1) * pop_size`` evaluations, as OMOPSO-RL's does:

- MOPSO-CD (pymoo's ``MOPSO_CD``: crowding-distance leaders and archive). pymoo's ``_setup``
  evaluates a first swarm that ``_initialize_infill`` then replaces by a fresh one (two
  initial evaluations of ``pop_size``); :class:`BudgetedMOPSOCD` keeps pymoo's search
  unchanged, random draws included, but skips that discarded evaluation, and stops on the
  problem's own evaluation count (:class:`EvaluationBudget`): never more than the budget.
- CMOPSO (pymoo's ``CMOPSO``, Zhang et al. 2018: competitive leaders, SPEA2 survival), as
  pymoo ships it.

Options are pymoo's scalars of each algorithm; ``None`` keeps pymoo's default.
"""

from __future__ import annotations

from typing import Annotated, Any

from pymoo.algorithms.moo.cmopso import CMOPSO, CrowdingDistanceTournamentSurvival
from pymoo.algorithms.moo.mopso_cd import MOPSO_CD
from pymoo.core.algorithm import Algorithm
from pymoo.core.termination import Termination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.archive import MultiObjectiveArchive, SurvivalTruncation

from .baselines import _given
from .options import Range

Positive = Annotated[float, Range(0.0, None)]
Probability = Annotated[float, Range(0.0, 1.0)]
AtLeastOne = Annotated[int, Range(1, None)]


def evaluations_of(algorithm: Algorithm) -> int:
    """Evaluations so far, as the problem counts them (pymoo's evaluator count otherwise)."""
    counts = getattr(algorithm.problem, "counts", None)
    if counts is not None:
        return int(counts()["evaluations"])
    return int(algorithm.evaluator.n_eval)


class EvaluationBudget(Termination):
    """Stop once the problem has made ``n_max_evals`` evaluations."""

    def __init__(self, n_max_evals: int) -> None:
        super().__init__()
        self.n_max_evals = int(n_max_evals)

    def _update(self, algorithm) -> float:
        return evaluations_of(algorithm) / self.n_max_evals


class _NoEvaluation:
    """Stands in for pymoo's evaluator while MOPSO-CD's ``_setup`` would evaluate a swarm that
    its initialisation discards at once."""

    def eval(self, problem, pop, **kwargs):
        return pop


class BudgetedMOPSOCD(MOPSO_CD):
    """pymoo's MOPSO-CD held to ``pop_size`` evaluations per generation.

    A generation termination ``n_gen = G`` (the runner's) becomes a budget of ``G * pop_size``
    evaluations counted by the problem; the initial swarm is evaluated once.
    """

    termination: Termination  # pymoo's attributes, declared for the type checker
    evaluator: Any

    def setup(self, problem, **kwargs) -> Algorithm:
        super().setup(problem, **kwargs)
        if isinstance(self.termination, MaximumGenerationTermination):
            self.termination = EvaluationBudget(self.termination.n_max_gen * self.pop_size)
        return self

    def _setup(self, problem, **kwargs) -> None:
        evaluator, self.evaluator = self.evaluator, _NoEvaluation()
        try:
            super()._setup(problem, **kwargs)
        finally:
            self.evaluator = evaluator

    def _infill(self):
        infills = super()._infill()
        left = getattr(self.termination, "n_max_evals", None)
        if left is not None:  # never past the budget, whatever the termination asked
            left -= evaluations_of(self)
            infills = infills[: max(int(left), 0)]
        return infills


def make_mopso_cd(
    pop_size: int,
    n_obj: int,
    *,
    w: Positive | None = None,
    c1: Positive | None = None,
    c2: Positive | None = None,
    max_velocity_rate: Positive | None = None,
    archive_size: AtLeastOne | None = None,
) -> Algorithm:
    """MOPSO-CD with pymoo's defaults (w 0.6, c1 = c2 = 2, velocity 0.5, archive 200)."""
    options = _given(
        w=w, c1=c1, c2=c2, max_velocity_rate=max_velocity_rate, archive_size=archive_size
    )
    return BudgetedMOPSOCD(pop_size=pop_size, **options)


class _SeededTruncation(SurvivalTruncation):
    """A survival truncation that draws from the algorithm's generator."""

    def __init__(self, survival, problem, random_state) -> None:
        super().__init__(survival, problem=problem)
        self.random_state = random_state

    def __call__(self, sols, k):
        return self.survival.do(self.problem, sols, n_survive=k, random_state=self.random_state)


class SeededCMOPSO(CMOPSO):
    """pymoo's CMOPSO with its elite archive's tournaments drawn from the run's generator.

    pymoo's own truncation calls the tournament survival without a generator, so that it draws
    from a fresh, unseeded one: the same seed gave a different front every time. This builds
    the same archive (same survival, sizes and duplicate handling) seeded by the run.
    """

    def _setup(self, problem, **kwargs) -> None:
        super()._setup(problem, **kwargs)
        self.elites = MultiObjectiveArchive(
            truncation=_SeededTruncation(
                CrowdingDistanceTournamentSurvival(), problem, self.random_state
            ),
            max_size=self.pop_size,
            truncate_size=self.elite_size,
        )


def make_cmopso(
    pop_size: int,
    n_obj: int,
    *,
    max_velocity_rate: Positive | None = None,
    elite_size: AtLeastOne | None = None,
    mutation_rate: Probability | None = None,
) -> Algorithm:
    """CMOPSO with pymoo's defaults (velocity 0.2, 10 elites, mutation rate 0.5)."""
    options = _given(
        max_velocity_rate=max_velocity_rate, elite_size=elite_size, mutation_rate=mutation_rate
    )
    return SeededCMOPSO(pop_size=pop_size, **options)
