"""How the report prints numbers: one rule per column, the same on the page, in Markdown and LaTeX.

- HV (in [0, 1]): 4 decimals everywhere (its record's ``decimals``, :mod:`omopso_rl.analysis.indicators`).
- IGD+, GD+ (reward units): per environment, the decimals that give the largest mean of that
  indicator there four significant digits (0.8390, 18.77, 1877), at most six; mean and std alike.
- Returns (video tables, tooltips, captions): per objective of an environment, the decimals that
  give the largest absolute value of the reference front on it four significant digits.
- Average ranks, Friedman χ², Nemenyi CD: 2 decimals (the CD diagrams print the same).
- p-values: 3 decimals, ``< 0.001`` below that (every digit stays in the CSV and JSON files).
- A12: 2 decimals. Steps: integers with thousands separators. Fractions of steps: 2 decimals.
"""

from __future__ import annotations

import numpy as np

from ..analysis.indicators import INDICATOR_RECORDS

SIGNIFICANT_DIGITS = 4
MAX_DECIMALS = 6
RANK_DECIMALS = 2
P_DECIMALS = 3


def fixed(value: float | None, decimals: int) -> str:
    """``value`` to ``decimals`` decimals; "–" where undefined."""
    if value is None or not np.isfinite(value):
        return "–"
    return f"{value:.{decimals}f}"


def decimals_for(largest: float) -> int:
    """Decimals that give ``largest`` (an absolute value) four significant digits, at most six."""
    if not np.isfinite(largest) or largest <= 0:
        return SIGNIFICANT_DIGITS
    digits = SIGNIFICANT_DIGITS - 1 - int(np.floor(np.log10(largest)))
    return int(min(max(digits, 0), MAX_DECIMALS))


def indicator_decimals(indicator: str, means: list[float]) -> int:
    """The decimals of one indicator on one environment, from its algorithms' means."""
    record = INDICATOR_RECORDS.get(indicator)
    if record is not None and record.decimals is not None:
        return record.decimals
    finite = [abs(m) for m in means if m is not None and np.isfinite(m)]
    return decimals_for(max(finite, default=0.0))


def p_value(value: float | None) -> str:
    """A p-value: 3 decimals, ``< 0.001`` below."""
    if value is None or not np.isfinite(value):
        return "–"
    if value < 10**-P_DECIMALS:
        return f"< {10**-P_DECIMALS:.{P_DECIMALS}f}"
    return f"{value:.{P_DECIMALS}f}"


def statistic(value: float | None) -> str:
    """An average rank, a χ² or a critical difference: 2 decimals."""
    return fixed(value, RANK_DECIMALS)


def returns_decimals(reference: np.ndarray) -> list[int]:
    """Per objective, the decimals of returns on an environment (from its reference front)."""
    reference = np.asarray(reference, dtype=float)
    if reference.ndim != 2 or not len(reference):
        return []
    largest = np.nanmax(np.abs(np.where(np.isfinite(reference), reference, np.nan)), axis=0)
    return [decimals_for(float(v)) for v in largest]
