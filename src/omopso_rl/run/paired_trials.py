"""Paired trials (common random numbers): what the algorithms of one trial of a study share.

In a study with ``paired = true``, trial ``k`` on environment ``e`` has the *trial seed*
``trial_seed(study_seed, e, k)``, the same for every algorithm; each job keeps its own seed
``derive_seed(study_seed, e, algorithm, k)`` for the algorithm's own draws (mutation, leaders,
selection). From the trial seed come

- the initial population: ``pop_size`` weight vectors drawn uniformly in the bounds
  (:func:`initial_population`), handed to every algorithm whose first population is a sample
  of the bounds (OMOPSO-RL, OMOPSO-RL+, NSGA-II, NSGA-III, MOEA/D, SMS-EMOA) in place of its
  own draw (:func:`start_from`);
- the episodes: the problem's seed is ``evaluation_seed(trial_seed)``, so the ``n``-th
  evaluation call of every algorithm of the trial resets its episodes with the same seeds;
- the held-out episodes: chosen from the trial seed so that they avoid the training episodes
  of the first :func:`avoided_calls` calls, a bound on the calls of every algorithm of the
  trial, and therefore are the same for all of them and disjoint from all their training
  episodes.

An algorithm that does not start from a sample of the bounds shares only the episodes and the
held-out episodes (PGMORL trains networks of its own; an algorithm that starts from a mean
and a step size would need a hook ``start_from(X)`` of its own to take anything from ``X``).
A run records what it shared in config.json's ``paired`` entry.
"""

from __future__ import annotations

import numpy as np
from pymoo.algorithms.base.genetic import GeneticAlgorithm

from ..core.seeding import derive_seed

TRIAL_KEY = "paired"


def trial_seed(study_seed: int, env_id: str, trial: int) -> int:
    """The seed that every algorithm of trial ``trial`` on ``env_id`` shares."""
    return derive_seed(study_seed, env_id, trial, TRIAL_KEY)


def initial_population(seed: int, pop_size: int, xl, xu) -> np.ndarray:
    """``pop_size`` vectors drawn uniformly in ``[xl, xu]`` from the trial seed ``seed``."""
    xl, xu = np.asarray(xl, dtype=float), np.asarray(xu, dtype=float)
    rng = np.random.default_rng(derive_seed(seed, "initial population"))
    return xl + rng.random((int(pop_size), len(xl))) * (xu - xl)


def start_from(algorithm, X: np.ndarray) -> bool:
    """Hand ``X`` to ``algorithm`` as its first population; False where it takes none.

    An algorithm with a ``start_from(X)`` method (OMOPSO) decides itself; a pymoo genetic
    algorithm gets ``X`` as its sampling.
    """
    hook = getattr(algorithm, "start_from", None)
    if callable(hook):
        hook(np.array(X, dtype=float))
        return True
    if isinstance(algorithm, GeneticAlgorithm):
        algorithm.initialization.sampling = np.array(X, dtype=float)
        return True
    return False


def evaluation_basis(spec) -> int:
    """The seed that a run's episodes and held-out episodes come from: the trial seed in a
    paired study, the run's own seed otherwise."""
    return spec.seed if spec.trial_seed is None else spec.trial_seed


def avoided_calls(spec, calls: int) -> int | None:
    """The training calls whose episodes a paired run's held-out episodes avoid: at least
    ``(generations + 1) * pop_size``, more than any algorithm of the trial makes (each call
    evaluates at least one policy), or the run's own ``calls`` if more. None when unpaired:
    the run's own calls are avoided."""
    if spec.trial_seed is None:
        return None
    return max(int(calls), (spec.generations + 1) * spec.pop_size)


def pairing_entry(spec, shared_population: bool, calls: int) -> dict:
    """config.json's ``paired`` entry: the trial seed and what the run shared with the other
    algorithms of its trial."""
    return {
        "trial_seed": int(spec.trial_seed),
        "initial_population": "shared" if shared_population else "own",
        "episodes": "shared",
        "held_out": "shared" if avoided_calls(spec, calls) == avoided_calls(spec, 0) else "own",
        "avoided_calls": avoided_calls(spec, calls),
    }
