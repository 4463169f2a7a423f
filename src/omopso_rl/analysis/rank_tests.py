"""The pairwise tests of two samples: the rank-sum test with the Vargha-Delaney effect size,
and the signed-rank test paired by trial (the conventions are in :mod:`omopso_rl.analysis.summary`).

Both the summary (:mod:`omopso_rl.analysis.summary`) and the winner-against-all tests
(:mod:`omopso_rl.analysis.winner_tests`) use them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

ALPHA = 0.05


def vargha_delaney_a(reference: ArrayLike, other: ArrayLike, higher_is_better: bool) -> float:
    """The probability that a ``reference`` value is better than an ``other`` one (ties half)."""
    x = np.asarray(reference, dtype=float)[:, None]
    y = np.asarray(other, dtype=float)[None, :]
    better = x > y if higher_is_better else x < y
    return float(np.mean(better + 0.5 * (x == y)))


def rank_sum(
    reference: ArrayLike,
    other: ArrayLike,
    higher_is_better: bool,
    alpha: float = ALPHA,
) -> dict | None:
    """The two-sided rank-sum (Mann-Whitney U) test of ``reference`` against ``other``:
    ``outcome`` (``"better"``/``"worse"``/``"tie"``, is ``reference`` significantly better?),
    ``p_value`` and ``a12``; None when either sample has fewer than 2 values."""
    x = np.asarray(reference, dtype=float)
    y = np.asarray(other, dtype=float)
    if len(x) < 2 or len(y) < 2:
        return None
    result = stats.mannwhitneyu(x, y, alternative="two-sided", method="auto")
    a12 = vargha_delaney_a(x, y, higher_is_better)
    p_value = float(result.pvalue) if np.isfinite(result.pvalue) else None
    outcome = "tie"
    if p_value is not None and p_value < alpha:
        outcome = "better" if a12 > 0.5 else "worse"  # a12 is U / (n m) in the indicator's sense
    return {"outcome": outcome, "p_value": p_value, "a12": a12}


def rank_sum_test(
    reference: ArrayLike,
    other: ArrayLike,
    higher_is_better: bool,
    alpha: float = ALPHA,
) -> str | None:
    """``"better"``/``"worse"``/``"tie"``: is ``reference`` significantly better than ``other``?

    Two-sided rank-sum (Mann-Whitney U) test; None when either sample has fewer than 2 values.
    """
    test = rank_sum(reference, other, higher_is_better, alpha)
    return None if test is None else test["outcome"]


def signed_rank(
    reference: ArrayLike,
    other: ArrayLike,
    higher_is_better: bool,
    alpha: float = ALPHA,
) -> dict | None:
    """The two-sided Wilcoxon signed-rank test of ``reference`` against ``other``, paired
    element by element (trial by trial): ``outcome``, ``p_value`` and ``paired_effect`` (the
    share of pairs in which ``reference`` is better, ties half); None below 2 pairs."""
    x = np.asarray(reference, dtype=float)
    y = np.asarray(other, dtype=float)
    if x.shape != y.shape:
        raise ValueError("a paired test needs as many values on each side")
    if len(x) < 2:
        return None
    d = x - y if higher_is_better else y - x
    paired_effect = float(np.mean((d > 0) + 0.5 * (d == 0)))
    nonzero = d[d != 0]
    if not len(nonzero):
        return {"outcome": "tie", "p_value": 1.0, "paired_effect": paired_effect}
    result = stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided", method="auto")
    p_value = float(result.pvalue) if np.isfinite(result.pvalue) else None
    ranks = stats.rankdata(np.abs(nonzero))
    plus, minus = ranks[nonzero > 0].sum(), ranks[nonzero < 0].sum()
    outcome = "tie"
    if p_value is not None and p_value < alpha and plus != minus:
        outcome = "better" if plus > minus else "worse"
    return {"outcome": outcome, "p_value": p_value, "paired_effect": paired_effect}


def _trial_order(label: str) -> tuple:
    return (0, int(label), "") if label.isdigit() else (1, 0, label)


def paired_samples(
    reference: Mapping[str, float], other: Mapping[str, float]
) -> tuple[np.ndarray, np.ndarray]:
    """The values of the trials both sides have (trial -> value), in trial order."""
    common = sorted(set(reference) & set(other), key=_trial_order)
    return (
        np.array([reference[t] for t in common], dtype=float),
        np.array([other[t] for t in common], dtype=float),
    )
