"""What a search did each generation, beside its front: ``diagnostics.csv`` of a run folder.

Every algorithm gets the mean length of the generation's training episodes and the spread of
its population (the RMS distance of its members to their mean, per weight); an algorithm
with a ``diagnostics()`` method adds what it reports (OMOPSO: the ε-archive's and the leaders'
sizes, the mean ``|v|`` per weight, the share of weights at a bound, the shares of personal
bests replaced and of moved particles kept). A cell is empty where a value does not apply.
"""

from __future__ import annotations

import math

import numpy as np

DIAGNOSTICS_FILE = "diagnostics.csv"
# The columns of diagnostics.csv, after ``generation``.
DIAGNOSTICS = (
    "mean_episode_length",
    "population_spread",
    "archive_size",
    "leaders",
    "mean_abs_velocity",
    "at_bounds",
    "personal_best_replaced",
    "moved_kept",
)


def population_spread(X: np.ndarray | None) -> float:
    """RMS distance of the rows of ``X`` to their mean, per column (NaN without rows)."""
    if X is None or not np.size(X):
        return math.nan
    X = np.asarray(X, dtype=float).reshape(len(X), -1)
    return float(np.sqrt(np.mean((X - X.mean(axis=0)) ** 2)))


def generation_diagnostics(algorithm, counts: dict[str, int], before: dict[str, int]) -> dict:
    """One generation's row: from the problem's counts now and ``before`` it, the algorithm's
    population and its own ``diagnostics()`` where it has one."""
    episodes = counts["episodes"] - before["episodes"]
    row = dict.fromkeys(DIAGNOSTICS, math.nan)
    row["mean_episode_length"] = (
        (counts["steps"] - before["steps"]) / episodes if episodes else math.nan
    )
    population = getattr(algorithm, "pop", None)
    row["population_spread"] = population_spread(
        None if population is None or not len(population) else population.get("X")
    )
    own = getattr(algorithm, "diagnostics", None)
    if callable(own):
        row.update({key: float(value) for key, value in own().items() if key in row})
    return row


def diagnostics_rows(columns: dict[str, list[float]]):
    """The rows of diagnostics.csv from its columns (empty cells for NaN)."""
    for generation, values in enumerate(zip(*(columns[c] for c in DIAGNOSTICS), strict=True)):
        yield [generation, *("" if math.isnan(v) else repr(float(v)) for v in values)]
