"""The statistics of a paired study: the trials are the blocks.

In a paired study (:mod:`omopso_rl.run.paired_trials`) trial ``k`` of every algorithm on an
environment started from the same policies and met the same episodes, so the runs of one
environment and trial form a block. Per indicator:

- **Ranks**: within each environment × trial block the algorithms are ranked on that run's
  value, 1 = best, ties averaged; only complete blocks (every algorithm has that trial) are
  ranked, so there are environments × trials blocks where every run is there. The average
  rank is the mean over the blocks.
- **Friedman** and the **Nemenyi critical difference** over those blocks
  (:func:`omopso_rl.analysis.summary.rank_analysis`, the same code as the unpaired design).
- **The reference against each other algorithm**: the two-sided Wilcoxon signed-rank test
  (:func:`omopso_rl.analysis.rank_tests.signed_rank`) over every (environment, trial) pair that
  both have, the k - 1 p-values corrected with Holm's step-down method
  (:func:`omopso_rl.analysis.winner_tests.holm`). ``outcome`` is the reference's side
  (``"better"``: the reference significantly better after the correction), ``direction`` the
  side of the larger signed rank sum whatever the p-value.

The ranking pooled over the indicators (``overall``) ranks the same runs in every environment ×
trial × indicator block; the indicators of one run are not independent blocks, so it is
**descriptive**: average ranks only, no Friedman test and no critical difference.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

from .rank_tests import ALPHA, paired_samples, signed_rank
from .winner_tests import holm

DESIGN = "environment × trial"
TrialValues = Mapping[str, Mapping[str, Mapping[str, float]]]  # env -> algorithm -> trial -> value


def _trial_order(label: str) -> tuple:
    return (0, int(label), "") if label.isdigit() else (1, 0, label)


def trial_blocks(
    trials: TrialValues, algorithms: Sequence[str], environments: Sequence[str]
) -> tuple[np.ndarray, list[list[str]]]:
    """The (blocks, algorithms) matrix of one indicator's run values and its blocks
    ([env, trial] each): every environment × trial that every algorithm has, in environment
    and trial order."""
    rows: list[list[float]] = []
    blocks: list[list[str]] = []
    for env in environments:
        per = trials.get(env, {})
        if not all(a in per for a in algorithms):
            continue
        common = set.intersection(*(set(per[a]) for a in algorithms)) if algorithms else set()
        for trial in sorted(common, key=_trial_order):
            rows.append([per[a][trial] for a in algorithms])
            blocks.append([env, trial])
    return np.array(rows, dtype=float).reshape(-1, len(algorithms)), blocks


def _direction(reference: np.ndarray, other: np.ndarray, higher_is_better: bool) -> str:
    """The side of the larger signed rank sum: ``"better"`` (the reference's), ``"worse"``,
    ``"tie"`` where they are equal or every difference is zero."""
    d = reference - other if higher_is_better else other - reference
    nonzero = d[d != 0]
    if not len(nonzero):
        return "tie"
    ranks = stats.rankdata(np.abs(nonzero))
    plus, minus = ranks[nonzero > 0].sum(), ranks[nonzero < 0].sum()
    return "better" if plus > minus else "worse" if minus > plus else "tie"


def reference_tests(
    trials: TrialValues,
    reference: str,
    algorithms: Sequence[str],
    environments: Sequence[str],
    higher_is_better: bool,
    alpha: float = ALPHA,
) -> dict[str, dict]:
    """The signed-rank test of ``reference`` against each other algorithm, paired by
    (environment, trial) over every environment, Holm-corrected over the tests made.

    algorithm -> {"n_pairs", "p_value", "p_holm", "paired_effect", "direction", "outcome"};
    ``outcome`` (the reference's side) is ``"better"``/``"worse"`` where ``p_holm`` < α, else
    ``"tie"``; a comparison with fewer than 2 pairs has None for its p-values and outcome and
    takes no part in the correction. {} without the reference.
    """
    if not any(reference in trials.get(env, {}) for env in environments):
        return {}
    raw: dict[str, dict] = {}
    for a in algorithms:
        if a == reference:
            continue
        x_parts, y_parts = [], []
        for env in environments:
            per = trials.get(env, {})
            if reference in per and a in per:
                x, y = paired_samples(per[reference], per[a])
                x_parts.append(x)
                y_parts.append(y)
        x = np.concatenate(x_parts) if x_parts else np.array([])
        y = np.concatenate(y_parts) if y_parts else np.array([])
        test = signed_rank(x, y, higher_is_better, alpha)
        raw[a] = {
            "n_pairs": int(len(x)),
            "p_value": None if test is None else test["p_value"],
            "paired_effect": None if test is None else test["paired_effect"],
            "direction": _direction(x, y, higher_is_better) if len(x) else None,
        }
    tested = [a for a, t in raw.items() if t["p_value"] is not None]
    adjusted = dict(zip(tested, holm([raw[a]["p_value"] for a in tested]), strict=True))
    for a, test in raw.items():
        p_holm = adjusted.get(a)
        test["p_holm"] = p_holm
        if p_holm is None:
            test["outcome"] = None
        elif p_holm < alpha and test["direction"] in ("better", "worse"):
            test["outcome"] = test["direction"]
        else:
            test["outcome"] = "tie"
    return raw
