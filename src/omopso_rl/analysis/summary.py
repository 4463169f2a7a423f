"""The paper's statistics: mean ± std per cell, best/second marks, rank-sum tests of a reference
algorithm (OMOPSO-RL by default) against each other one, average ranks, the Friedman test and the Nemenyi critical difference.

Input is a long-form table, one row per (env, algorithm, trial, indicator) with its final value.

- Cells: mean, sample standard deviation (ddof = 1; None for a single trial) and n per
  environment × algorithm × indicator.
- Marks: per environment and indicator, the algorithms with the best mean are ``best`` and those
  with the next distinct mean ``second`` (ties share a mark).
- Tests: two-sided Wilcoxon rank-sum test at α, computed as the equivalent Mann-Whitney U test
  (``scipy.stats.mannwhitneyu``, ``method="auto"``: the exact distribution for small samples
  without ties, the normal approximation with tie correction otherwise). ``vs_reference`` of
  an algorithm's cell is ``"better"`` (arrow ↑) where the reference algorithm (``omopso`` unless
  chosen otherwise) is significantly better than that algorithm,
  ``"worse"`` (↓) where it is significantly worse and ``"tie"`` (↔) otherwise; the direction
  follows the U statistic and the indicator's sense (HV higher is better, IGD+/GD+ lower).
  It is None for the reference itself, and where either side has fewer than two trials.
  ``row_vs_reference`` is the same outcome seen from the cell's own algorithm (``"better"``:
  this algorithm is significantly better than the reference), and the cell's ``arrow`` shows
  it: ↑ better, ↓ worse, ↔ no significant difference; ``a12_row`` is 1 - ``a12``.
- Winner against all: the best mean of each environment and indicator is tested against every
  other algorithm, Holm-corrected (:mod:`omopso_rl.analysis.winner_tests`): ``vs_winner`` and ``p_holm``
  per cell, ``winners[env]`` = {"winner", "beats_all"} per indicator.
  Each such cell also holds the test's ``p_value`` and ``a12``, the Vargha-Delaney effect size
  of the reference over that algorithm: the probability that a reference run is better than
  one of the other's, ties counted half (0.5 = no effect; at 5 trials against 5 a two-sided
  p < 0.05 needs A ≥ 0.92 or ≤ 0.08).
- Paired tests (a paired study, :mod:`omopso_rl.run.paired_trials`): per environment the two-sided
  Wilcoxon signed-rank test over the trials that both algorithms have, paired by trial
  (``scipy.stats.wilcoxon``). The differences are oriented so that positive means the
  reference is better. Zero differences are dropped (Wilcoxon's convention,
  ``zero_method="wilcox"``); equal absolute differences share their average rank. The p-value
  is exact (``method="auto"``): the signed-rank distribution without ties or zeros, the
  enumeration of every sign assignment with them (up to 13 trials; beyond, with ties or zeros,
  the normal approximation). Every difference zero: p = 1, no arrow. The direction of a
  significant result is that of the larger of the two signed rank sums. ``paired_effect`` is
  the share of trials in which the reference is better, zero differences counted half (0.5 =
  no effect); it is reported for a paired study whichever test gives the arrows.
- Ranks: per block (an environment, for one indicator; an environment × indicator pair for the
  pooled "overall" ranking) the algorithms are ranked on their mean values, 1 = best, ties
  averaged. Only complete blocks (every algorithm present) are ranked.
- Friedman: χ² with the tie correction, from the ranks (the same value as
  ``scipy.stats.friedmanchisquare``, which needs three algorithms; this works from two),
  p-value from χ² with k - 1 degrees of freedom. None where it is undefined (fewer than two
  algorithms or blocks, or every block all ties).
- Nemenyi: CD = q_α · sqrt(k (k + 1) / (6 N)), q_α = studentized_range.ppf(1 - α, k, ∞) / √2.
- A paired study's blocks are its trials (:mod:`omopso_rl.analysis.trial_blocks`): per
  indicator the ranks, Friedman and Nemenyi are over environment × trial blocks of run values,
  each indicator has ``design`` and ``reference_tests`` (the reference's Holm-corrected
  signed-rank tests, paired by environment and trial), and the pooled ranking is descriptive
  (``descriptive``: no Friedman test, no CD). The unpaired design above is the paper's.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from ..algorithms.names import DISPLAY_NAMES
from ..core.envs import PAPER_ENVIRONMENTS
from ..core.errors import UserError
from .indicators import HIGHER_IS_BETTER, INDICATOR_NAMES
from .rank_tests import (
    ALPHA,
    paired_samples,
    rank_sum,
    rank_sum_test,
    signed_rank,
    vargha_delaney_a,
)
from .trial_blocks import DESIGN, reference_tests, trial_blocks
from .winner_tests import winner_tests

__all__ = [  # the pairwise tests are read from here too
    "ALPHA",
    "paired_samples",
    "rank_sum",
    "rank_sum_test",
    "signed_rank",
    "vargha_delaney_a",
]
REFERENCE_ALGORITHM = "omopso"
ALGORITHM_ORDER: tuple[str, ...] = tuple(DISPLAY_NAMES)
ARROWS: dict[str | None, str] = {"better": "↑", "worse": "↓", "tie": "↔", None: ""}
# The outcome seen from the other side of a test: the reference better is the row worse.
FLIPPED: dict[str | None, str | None] = {
    "better": "worse",
    "worse": "better",
    "tie": "tie",
    None: None,
}
TABLE_COLUMNS: tuple[str, ...] = ("env", "algorithm", "trial", "indicator", "value")
TESTS = ("rank-sum", "signed-rank")


@dataclass(frozen=True)
class Observation:
    """One final indicator value of one run."""

    env: str
    algorithm: str
    trial: str
    indicator: str
    value: float


def order_algorithms(names: Iterable[str], order: Sequence[str] = ()) -> list[str]:
    """``names`` in ``order`` (a study's own), then the others in the paper's algorithm order,
    unknown names after it in alphabetical order."""
    names = set(names)
    first = [a for a in dict.fromkeys(order) if a in names]
    known = [a for a in ALGORITHM_ORDER if a in names and a not in first]
    return first + known + sorted(names - set(known) - set(first))


def choose_reference(reference: str | None, algorithms: Sequence[str]) -> tuple[str, str | None]:
    """The reference algorithm among ``algorithms`` (in their order) and a note where it is
    not the one asked for: ``reference`` itself (a one-line UserError where it is not one of
    them), else :data:`REFERENCE_ALGORITHM`, else the first of ``algorithms``."""
    if reference is not None:
        if reference not in algorithms:
            raise UserError(
                f"the reference algorithm {reference!r} is not an algorithm of these results; "
                f"choose one of {', '.join(algorithms)}"
            )
        return reference, None
    if REFERENCE_ALGORITHM in algorithms or not algorithms:
        return REFERENCE_ALGORITHM, None
    chosen = algorithms[0]
    return chosen, (
        f"the default reference algorithm, {REFERENCE_ALGORITHM}, is not among these results: "
        f"the reference is {chosen}, the first algorithm in the table's order"
    )


def order_environments(names: Iterable[str]) -> list[str]:
    """The paper's environment order, other environments after it in alphabetical order."""
    names = set(names)
    known = [e for e in PAPER_ENVIRONMENTS if e in names]
    return known + sorted(names - set(known))


# --- ranks, Friedman, Nemenyi ------------------------------------------------------------------


def block_ranks(values: np.ndarray, higher_is_better: bool | Sequence[bool]) -> np.ndarray:
    """Ranks within each row (block) of a (blocks, algorithms) matrix: 1 = best, ties averaged.

    ``higher_is_better`` is one flag for every block or one per block.
    """
    values = np.asarray(values, dtype=float)
    sense = np.broadcast_to(np.asarray(higher_is_better, dtype=bool), (values.shape[0],))
    oriented = np.where(sense[:, None], -values, values)
    return stats.rankdata(oriented, axis=1, method="average")


def friedman_from_ranks(ranks: np.ndarray) -> tuple[float | None, float | None]:
    """Friedman χ² (tie-corrected) and its p-value from a (blocks, algorithms) rank matrix."""
    ranks = np.asarray(ranks, dtype=float)
    n_blocks, k = ranks.shape
    if k < 2 or n_blocks < 2:
        return None, None
    tie_sum = 0.0
    for row in ranks:
        _, counts = np.unique(row, return_counts=True)
        tie_sum += float((counts**3 - counts).sum())
    correction = 1.0 - tie_sum / (k * (k * k - 1) * n_blocks)
    if correction <= 0:
        return None, None
    rank_sums = ranks.sum(axis=0)
    statistic = 12.0 / (n_blocks * k * (k + 1)) * (rank_sums**2).sum() - 3.0 * n_blocks * (k + 1)
    statistic /= correction
    return float(statistic), float(stats.chi2.sf(statistic, k - 1))


def nemenyi_q(k: int, alpha: float = ALPHA) -> float:
    """q_α of the Nemenyi test for ``k`` algorithms (Demšar 2006)."""
    return float(stats.studentized_range.ppf(1.0 - alpha, k, np.inf) / math.sqrt(2.0))


def critical_difference(k: int, n_blocks: int, alpha: float = ALPHA) -> float | None:
    """Nemenyi critical difference of average ranks, ``k`` algorithms over ``n_blocks`` blocks."""
    if k < 2 or n_blocks < 1:
        return None
    return nemenyi_q(k, alpha) * math.sqrt(k * (k + 1) / (6.0 * n_blocks))


def rank_analysis(
    values: np.ndarray,
    algorithms: Sequence[str],
    higher_is_better: bool | Sequence[bool],
    alpha: float = ALPHA,
) -> dict:
    """Average ranks, Friedman test and Nemenyi CD of a (blocks, algorithms) matrix of means."""
    values = np.asarray(values, dtype=float).reshape(-1, len(algorithms))
    if values.shape[0] == 0:
        return {
            "average_ranks": {},
            "friedman": {"statistic": None, "pvalue": None},
            "critical_difference": None,
            "n_blocks": 0,
        }
    ranks = block_ranks(values, higher_is_better)
    statistic, pvalue = friedman_from_ranks(ranks)
    return {
        "average_ranks": dict(zip(algorithms, ranks.mean(axis=0).tolist(), strict=True)),
        "friedman": {"statistic": statistic, "pvalue": pvalue},
        "critical_difference": critical_difference(len(algorithms), values.shape[0], alpha),
        "n_blocks": int(values.shape[0]),
    }


# --- cells: marks -------------------------------------------------------------------------------


def best_marks(means: Mapping[str, float], higher_is_better: bool) -> dict[str, str | None]:
    """``"best"`` for the algorithms with the best mean, ``"second"`` for the next distinct mean."""
    finite = sorted({v for v in means.values() if np.isfinite(v)}, reverse=higher_is_better)
    marks: dict[str, str | None] = {}
    for algorithm, value in means.items():
        if finite and value == finite[0]:
            marks[algorithm] = "best"
        elif len(finite) > 1 and value == finite[1]:
            marks[algorithm] = "second"
        else:
            marks[algorithm] = None
    return marks


def _cell(samples: np.ndarray) -> dict:
    return {
        "mean": float(samples.mean()),
        "std": float(samples.std(ddof=1)) if len(samples) > 1 else None,
        "n": int(len(samples)),
    }


# --- the whole summary ---------------------------------------------------------------------------


def group_trials(
    observations: Iterable[Observation],
) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """indicator -> env -> algorithm -> {trial: value}, non-finite values left out."""
    nested: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for o in observations:
        if np.isfinite(o.value):
            cell = nested.setdefault(o.indicator, {}).setdefault(o.env, {})
            cell.setdefault(o.algorithm, {})[o.trial] = o.value
    return nested


def group(observations: Iterable[Observation]) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """indicator -> env -> algorithm -> values over trials (in trial order), non-finite left out."""
    nested: dict[str, dict[str, dict[str, list[tuple[str, float]]]]] = {}
    for o in observations:
        if not np.isfinite(o.value):
            continue
        nested.setdefault(o.indicator, {}).setdefault(o.env, {}).setdefault(o.algorithm, [])
        nested[o.indicator][o.env][o.algorithm].append((o.trial, o.value))
    return {
        indicator: {
            env: {a: np.array([v for _, v in sorted(pairs)]) for a, pairs in cells.items()}
            for env, cells in envs.items()
        }
        for indicator, envs in nested.items()
    }


def summarise(
    observations: Iterable[Observation],
    alpha: float = ALPHA,
    reference: str | None = None,
    test: str = "rank-sum",
    paired: bool = False,
    indicators: Sequence[str] = INDICATOR_NAMES,
    order: Sequence[str] | None = None,
) -> dict:
    """Every statistic of the paper's Table 1 and Figure 3, as a JSON-ready dict.

    Keys: ``algorithms``, ``environments``, ``indicators``, ``alpha``, one entry per indicator
    (``cells``, ``average_ranks``, ``friedman``, ``critical_difference``, ``n_blocks``,
    ``blocks``) and ``overall`` (the same ranking, pooled over every environment × indicator).
    ``reference`` is the algorithm whose ``test`` (``"rank-sum"`` or ``"signed-rank"``, the
    latter paired by trial) against every other fills the arrows. With ``paired`` (a paired
    study) the summary also says ``paired`` and ``test``, and each tested cell has its
    ``paired_effect``; without, it is what it was before paired studies existed.
    ``indicators``: those summarised (Table 1's by default; the report's Table 2 has EUM and
    cardinality), the other observations left out. ``reference`` must be one of the
    algorithms observed (a one-line UserError otherwise); None: :data:`REFERENCE_ALGORITHM`
    where it was observed, else the first algorithm of the order (the summary's
    ``reference_note`` then says so). ``order``: the algorithms' order (a study's own, e.g.);
    those it leaves out follow in :func:`order_algorithms`' order.
    """
    if test not in TESTS:
        raise UserError(f"unknown test {test!r}; choose one of {', '.join(TESTS)}")
    if test == "signed-rank" and not paired:
        raise UserError("the signed-rank test pairs trials: it needs a paired study")
    observations = list(observations)
    by_trial = group_trials(observations)
    grouped = group(observations)
    if not grouped:
        raise UserError("no observations to summarise")
    indicators = [i for i in indicators if i in grouped]
    observed = {a for envs in grouped.values() for c in envs.values() for a in c}
    algorithms = order_algorithms(observed, order or ())
    reference, note = choose_reference(reference, algorithms)
    environments = order_environments({e for envs in grouped.values() for e in envs})
    summary: dict = {
        "algorithms": algorithms,
        "environments": environments,
        "indicators": indicators,
        "alpha": alpha,
        "reference_algorithm": reference,
    }
    if note:
        summary["reference_note"] = note
    if paired:
        summary.update(paired=True, test=test)
    pooled_values, pooled_sense, pooled_blocks = [], [], []
    for indicator in indicators:
        higher = HIGHER_IS_BETTER[indicator]
        cells: dict[str, dict[str, dict]] = {}
        winners: dict[str, dict | None] = {}
        block_values, blocks = [], []
        for env in environments:
            samples = grouped[indicator].get(env)
            if not samples:
                continue
            present = [a for a in algorithms if a in samples]
            env_cells = {a: _cell(samples[a]) for a in present}
            marks = best_marks({a: env_cells[a]["mean"] for a in present}, higher)
            reference_sample = samples.get(reference)
            trials = by_trial[indicator][env]
            for a in present:
                unpaired = pairs = None
                if reference_sample is not None and a != reference:
                    unpaired = rank_sum(reference_sample, samples[a], higher, alpha)
                    if paired:
                        pairs = signed_rank(
                            *paired_samples(trials[reference], trials[a]), higher, alpha
                        )
                shown = pairs if test == "signed-rank" else unpaired
                outcome = None if shown is None else shown["outcome"]
                env_cells[a].update(
                    vs_reference=outcome,
                    row_vs_reference=FLIPPED[outcome],
                    arrow=ARROWS[FLIPPED[outcome]],
                    mark=marks[a],
                    p_value=None if shown is None else shown["p_value"],
                    a12=None if unpaired is None else unpaired["a12"],
                    a12_row=None if unpaired is None else 1.0 - unpaired["a12"],
                )
                if paired:
                    env_cells[a]["paired_effect"] = (
                        None if pairs is None else pairs["paired_effect"]
                    )
            winners[env] = add_winner_tests(env_cells, samples, higher, alpha)
            cells[env] = env_cells
            if len(present) == len(algorithms):
                block_values.append([env_cells[a]["mean"] for a in algorithms])
                blocks.append(env)
        if paired:  # the trials are the blocks
            values, trial_rows = trial_blocks(by_trial[indicator], algorithms, environments)
            analysis = rank_analysis(values, algorithms, higher, alpha)
            tests = reference_tests(
                by_trial[indicator], reference, algorithms, environments, higher, alpha
            )
            summary[indicator] = {
                "cells": cells,
                **analysis,
                "blocks": trial_rows,
                "design": DESIGN,
                "reference_tests": tests,
                "winners": winners,
            }
            pooled_values += values.tolist()
            pooled_sense += [higher] * len(values)
            pooled_blocks += [[env, trial, indicator] for env, trial in trial_rows]
            continue
        analysis = rank_analysis(np.array(block_values), algorithms, higher, alpha)
        summary[indicator] = {"cells": cells, **analysis, "blocks": blocks, "winners": winners}
        pooled_values += block_values
        pooled_sense += [higher] * len(block_values)
        pooled_blocks += [[env, indicator] for env in blocks]
    overall = rank_analysis(np.array(pooled_values), algorithms, pooled_sense or True, alpha)
    if paired:  # one run's indicators are not independent blocks: ranks only
        overall.update(
            friedman={"statistic": None, "pvalue": None},
            critical_difference=None,
            design=f"{DESIGN} × indicator",
            descriptive=True,
        )
    summary["overall"] = {**overall, "blocks": pooled_blocks}
    return json_ready(summary)


def add_winner_tests(cells: dict, samples: dict, higher: bool, alpha: float) -> dict | None:
    """Test one environment's winner against every other algorithm (Holm-corrected rank-sum
    tests, :mod:`omopso_rl.analysis.winner_tests`); each cell gets ``vs_winner`` ("worse" where the
    winner is significantly better, "tie", None for the winner itself or without a test) and
    ``p_holm``; returns {"winner", "beats_all"} or None."""
    result = winner_tests(samples, {a: c["mean"] for a, c in cells.items()}, higher, alpha)
    for a, cell in cells.items():
        test = (result or {}).get("tests", {}).get(a)
        cell["vs_winner"] = None if test is None else FLIPPED[test["outcome"]]
        cell["p_holm"] = None if test is None else test["p_holm"]
    if result is None:
        return None
    return {"winner": result["winner"], "beats_all": result["beats_all"]}


def json_ready(value):
    """A copy of nested dicts/lists with numpy scalars as Python numbers and NaN/inf as None."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_ready(v) for v in value.tolist()]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


# --- reading a long-form table -------------------------------------------------------------------


def read_table(path: str | Path) -> list[Observation]:
    """Read a long-form CSV (env, algorithm, trial, indicator, value; extra columns ignored).

    With a ``generation`` column (as in a report's indicators.csv) only each run's last
    generation is kept. Any problem raises a one-line UserError.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such file")
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise UserError(f"{path}: cannot read the table ({error})") from None
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise UserError(f"{path} is empty")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in TABLE_COLUMNS if c not in header]
    if missing:
        raise UserError(f"{path} lacks the column(s) {', '.join(missing)}")
    if len(rows) == 1:
        raise UserError(f"{path} has a header but no rows")
    column = {name: header.index(name) for name in header}
    has_generation = "generation" in column
    latest: dict[tuple[str, str, str, str], tuple[float, float]] = {}
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise UserError(f"{path}, line {line}: expected {len(header)} fields, got {len(row)}")
        env, algorithm, trial, indicator, text = (row[column[c]].strip() for c in TABLE_COLUMNS)
        if indicator not in HIGHER_IS_BETTER:
            known = ", ".join(INDICATOR_NAMES)
            raise UserError(f"{path}, line {line}: unknown indicator {indicator!r} ({known})")
        if not env or not algorithm:
            raise UserError(f"{path}, line {line}: empty env or algorithm")
        try:
            value = float(text)
            generation = float(row[column["generation"]]) if has_generation else 0.0
        except ValueError:
            raise UserError(f"{path}, line {line}: not a number in {row!r}") from None
        key = (env, algorithm, trial, indicator)
        if key in latest and not has_generation:
            raise UserError(f"{path}, line {line}: duplicate row for {', '.join(key)}")
        if key not in latest or generation > latest[key][0]:
            latest[key] = (generation, value)
    return [Observation(*key, value) for key, (_, value) in latest.items()]
