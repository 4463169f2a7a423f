"""The winner-against-all test of Table 1 and what a study's size lets the tests reach.

For each environment and indicator, the **winner** is the algorithm with the best mean (the
first in the paper's order where means tie). It is tested against every other algorithm with
the two-sided rank-sum test of :func:`omopso_rl.analysis.summary.rank_sum`, and the k - 1 p-values
are corrected for multiple comparisons with Holm's step-down method. The winner **beats all**
when every corrected p-value is below α and the winner is the better side of each pair.

The power helpers say where no outcome can be significant whatever the data: the smallest
two-sided p-value of a rank-sum test of n trials against m is 2 / C(n + m, n) (complete
separation, exact distribution); the largest Friedman χ² over N blocks of k algorithms is
N (k - 1) (every block ranks them alike); and no Nemenyi test separates two average ranks
when CD ≥ k - 1, their largest possible difference.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

from .rank_tests import rank_sum


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (same order as given, each at most 1)."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p, kind="stable")
    n = len(p)
    adjusted = np.empty(n)
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (n - rank) * p[index]))
        adjusted[index] = running
    return adjusted.tolist()


def winner_tests(
    samples: Mapping[str, np.ndarray],
    means: Mapping[str, float],
    higher_is_better: bool,
    alpha: float,
) -> dict | None:
    """The winner of one environment and indicator against every other algorithm.

    ``samples``: algorithm -> values over trials; ``means``: algorithm -> mean, in the order
    of the table. Returns {"winner", "beats_all", "tests": {algorithm: {"p_value", "p_holm",
    "a12", "outcome"}}} (``outcome`` "better" where the winner is significantly better after
    Holm's correction, else "tie"); None with fewer than two algorithms or where a test cannot
    be made (a side with fewer than two trials).
    """

    finite = {a: m for a, m in means.items() if np.isfinite(m)}
    if len(finite) < 2:
        return None
    best = max(finite.values()) if higher_is_better else min(finite.values())
    winner = next(a for a, m in finite.items() if m == best)
    others = [a for a in finite if a != winner]
    raw: dict[str, dict] = {}
    for a in others:
        test = rank_sum(samples[winner], samples[a], higher_is_better, alpha)
        if test is None or test["p_value"] is None:
            return None
        raw[a] = test
    adjusted = holm([raw[a]["p_value"] for a in others])
    tests = {}
    for a, p_holm in zip(others, adjusted, strict=True):
        significant = p_holm < alpha and raw[a]["a12"] > 0.5
        tests[a] = {
            "p_value": raw[a]["p_value"],
            "p_holm": p_holm,
            "a12": raw[a]["a12"],
            "outcome": "better" if significant else "tie",
        }
    beats_all = all(t["outcome"] == "better" for t in tests.values())
    return {"winner": winner, "beats_all": beats_all, "tests": tests}


def smallest_rank_sum_p(n: int, m: int) -> float:
    """The smallest two-sided p-value a rank-sum test of ``n`` values against ``m`` can give."""
    return min(1.0, 2.0 / math.comb(n + m, n))


def smallest_signed_rank_p(n: int) -> float:
    """The smallest two-sided p-value a signed-rank test of ``n`` pairs can give (all of one
    sign): 2 / 2^n."""
    return 2.0 / 2**n if n else 1.0


def smallest_friedman_p(n_blocks: int, k: int) -> float | None:
    """The smallest Friedman p-value over ``n_blocks`` blocks of ``k`` algorithms."""
    if n_blocks < 2 or k < 2:
        return None
    return float(stats.chi2.sf(n_blocks * (k - 1), k - 1))


def power_notes(summary: dict, labels: Mapping[str, str]) -> list[str]:
    """Sentences saying which tests of ``summary`` cannot reach significance at its α, from
    the cells' numbers of trials and the blocks of each ranking (``labels``: indicator ->
    its name in the text)."""
    alpha = summary["alpha"]
    notes = []
    counts: set[int] = set()
    for indicator in summary["indicators"]:
        for cells in summary[indicator]["cells"].values():
            counts.update(c["n"] for c in cells.values() if c)
    smallest = min(counts, default=0)
    k = len(summary["algorithms"])
    signed = summary.get("test") == "signed-rank"  # a paired study's arrows
    if signed:
        signed_floor = smallest_signed_rank_p(smallest)
        if signed_floor >= alpha:
            notes.append(
                f"With {smallest} paired trials no signed-rank test can reach "
                f"p < {alpha:g} (the smallest possible p is {signed_floor:.4f}): every "
                "arrow is ↔ whatever the data."
            )
    if smallest >= 2 and k >= 2:
        p = smallest_rank_sum_p(smallest, smallest)
        if p >= alpha:
            if not signed:  # the arrows' test; the winner's is rank-sum either way
                notes.append(
                    f"With {smallest} trials against {smallest} no rank-sum test can reach "
                    f"p < {alpha:g} (the smallest possible p is {p:.3f}): every arrow is ↔ and "
                    "no winner can beat the others, whatever the data."
                )
        elif k > 2 and (k - 1) * p >= alpha:
            notes.append(
                f"With {smallest} trials against {smallest} and {k - 1} comparisons per row, "
                f"Holm's correction leaves the winner's smallest p at {(k - 1) * p:.3f} or more: "
                f"no winner can beat all the others at α = {alpha:g}."
            )
    friedman: dict[tuple[int, float], list[str]] = {}
    nemenyi: dict[float, list[str]] = {}
    for name in [*summary["indicators"], "overall"]:
        analysis = summary[name]
        if analysis.get("descriptive"):  # no test is made over it
            continue
        blocks = analysis["n_blocks"]
        floor = smallest_friedman_p(blocks, k)
        if floor is not None and floor >= alpha:
            friedman.setdefault((blocks, floor), []).append(labels.get(name, name))
        cd = analysis["critical_difference"]
        if cd is not None and cd >= k - 1 and k >= 2:
            nemenyi.setdefault(round(cd, 2), []).append(labels.get(name, name))
    for (blocks, floor), names in friedman.items():
        notes.append(
            f"With {blocks} blocks of {k} algorithms the Friedman test of {_join(names)} cannot "
            f"reach p < {alpha:g} (the smallest possible p is {floor:.3f})."
        )
    for cd, names in nemenyi.items():
        notes.append(
            f"The Nemenyi CD of {_join(names)} ({cd:.2f}) is at least k - 1 = {k - 1}, the "
            "largest possible difference of two average ranks: no pair can differ."
        )
    return notes


def _join(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
