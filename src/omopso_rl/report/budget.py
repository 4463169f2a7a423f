"""The indicators at fractions of the step budget, and what each algorithm's runs cost.

Where one algorithm learns from steps (PGMORL) and the others from whole evaluations, the
question a reader asks is *when* one passes the other. ``budget_fractions`` answers it on one
axis, environment steps: for each environment the budget is the largest number of steps any of
its runs spent (the equal budget of the study), and at 10 %, 25 %, 50 % and 100 % of it each
run's value is the indicator of its front after its last generation whose cumulative steps do
not exceed that share (training returns, as in ``indicators.csv``). A run that spent more than
the share on its first generation has no value there.

``run_costs`` is each algorithm's mean wall time per run and the steps per second it ran at.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..statistics import order_algorithms, order_environments
from .loading import RunResult

FRACTIONS = (0.1, 0.25, 0.5, 1.0)
# Indicators reported at each fraction (those present in the indicator rows).
FRACTION_INDICATORS = ("hv", "eum")


def _in_order(keys) -> list[tuple[str, str]]:
    """(env, algorithm) pairs in the report's order: environments, then the paper's algorithms."""
    keys = list(keys)
    envs = {e: i for i, e in enumerate(order_environments({e for e, _ in keys}))}
    algorithms = {a: i for i, a in enumerate(order_algorithms({a for _, a in keys}))}
    return sorted(keys, key=lambda k: (envs[k[0]], algorithms[k[1]]))


def environment_budgets(runs: Iterable[RunResult]) -> dict[str, float]:
    """env -> the most environment steps any of its runs spent (NaN where none says)."""
    budgets: dict[str, float] = {}
    for run in runs:
        spent = _last_finite(run.steps)
        known = budgets.get(run.env, np.nan)
        budgets[run.env] = float(np.nanmax([known, spent]))
    return budgets


def _last_finite(values: np.ndarray | None) -> float:
    if values is None:
        return np.nan
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite[-1]) if len(finite) else np.nan


def generation_at(run: RunResult, steps: float) -> int | None:
    """The last generation of ``run`` whose cumulative steps are at most ``steps``."""
    if run.steps is None:
        return None
    spent = np.asarray(run.steps, dtype=float)
    within = np.flatnonzero(np.isfinite(spent) & (spent <= steps))
    return int(run.generations[within[-1]]) if len(within) else None


def budget_fractions(
    rows: Iterable[tuple],
    runs: Sequence[RunResult],
    fractions: Sequence[float] = FRACTIONS,
    indicators: Sequence[str] = FRACTION_INDICATORS,
) -> list[dict]:
    """Mean, std and count over trials of each indicator at each fraction of the budget.

    ``rows`` are the per-generation indicator rows ``(env, algorithm, trial, generation,
    indicator, value)`` of ``indicators.csv``.
    """
    value = {
        (env, algorithm, trial, int(generation), indicator): float(v)
        for env, algorithm, trial, generation, indicator, v in rows
        if indicator in indicators
    }
    present = [i for i in indicators if any(key[4] == i for key in value)]
    budgets = environment_budgets(runs)
    groups: dict[tuple[str, str], list[RunResult]] = {}
    for run in runs:
        groups.setdefault((run.env, run.algorithm), []).append(run)
    table = []
    for env, algorithm in _in_order(groups):
        members = groups[(env, algorithm)]
        budget = budgets.get(env, np.nan)
        for fraction in fractions:
            row: dict = {
                "env": env,
                "algorithm": algorithm,
                "fraction": float(fraction),
                "steps": float(fraction * budget) if np.isfinite(budget) else None,
            }
            for indicator in present:
                sample = []
                for run in members:
                    generation = generation_at(run, fraction * budget)
                    if generation is None:
                        continue
                    v = value.get((env, algorithm, run.trial, generation, indicator), np.nan)
                    if np.isfinite(v):
                        sample.append(v)
                row[f"{indicator}_mean"] = float(np.mean(sample)) if sample else None
                row[f"{indicator}_std"] = float(np.std(sample, ddof=1)) if len(sample) > 1 else None
                row[f"{indicator}_n"] = len(sample)
            table.append(row)
    return table


def run_costs(runs: Iterable[RunResult]) -> list[dict]:
    """Per environment and algorithm: mean wall time and steps per run, and steps per second."""
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for run in runs:
        wall, run_steps = _last_finite(run.wall_time), _last_finite(run.steps)
        groups.setdefault((run.env, run.algorithm), []).append((wall, run_steps))
    table = []
    for env, algorithm in _in_order(groups):
        pairs = groups[(env, algorithm)]
        walls = np.array([w for w, _ in pairs])
        steps = np.array([s for _, s in pairs])
        known = np.isfinite(walls) & np.isfinite(steps) & (walls > 0)
        table.append(
            {
                "env": env,
                "algorithm": algorithm,
                "runs": len(pairs),
                "wall_time_s": float(np.mean(walls[known])) if known.any() else None,
                "steps": float(np.mean(steps[known])) if known.any() else None,
                "steps_per_s": float(np.sum(steps[known]) / np.sum(walls[known]))
                if known.any()
                else None,
            }
        )
    return table


def _number(value, digits: int = 4) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def fractions_markdown(rows: list[dict], display=str) -> str:
    """The budget-fraction table: one line per environment and algorithm, a column per share."""
    if not rows:
        return "No run recorded its environment steps.\n"
    indicators = [i for i in FRACTION_INDICATORS if f"{i}_mean" in rows[0]]
    fractions = sorted({r["fraction"] for r in rows})
    head = ["environment", "algorithm"] + [
        f"{i.upper()} at {f:.0%}" for i in indicators for f in fractions
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    keyed = {(r["env"], r["algorithm"], r["fraction"]): r for r in rows}
    for env, algorithm in dict.fromkeys((r["env"], r["algorithm"]) for r in rows):
        cells = [env, display(algorithm)]
        for indicator in indicators:
            for fraction in fractions:
                r = keyed[(env, algorithm, fraction)]
                mean, std = r[f"{indicator}_mean"], r[f"{indicator}_std"]
                cell = "–" if mean is None else _number(mean)
                if std is not None:
                    cell += f" ± {_number(std)}"
                cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    steps = {r["env"]: r["steps"] for r in rows if r["fraction"] == 1.0}
    budget = "; ".join(f"{env}: {s:,.0f} steps" for env, s in steps.items() if s is not None)
    return (
        "Mean ± std over trials of each indicator (training returns) at the last generation "
        "within each share of the environment's step budget (the most steps any of its runs "
        f"spent: {budget}); – where no run had finished a generation by then.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def costs_markdown(rows: list[dict], display=str) -> str:
    """The wall time of each algorithm's runs and the steps per second they ran at."""
    lines = [
        "| environment | algorithm | runs | wall time per run (s) | steps per run | steps/s |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        steps = "" if r["steps"] is None else f"{r['steps']:,.0f}"
        rate = "" if r["steps_per_s"] is None else f"{r['steps_per_s']:,.0f}"
        lines.append(
            f"| {r['env']} | {display(r['algorithm'])} | {r['runs']} | "
            f"{_number(r['wall_time_s'], 1)} | {steps} | {rate} |"
        )
    return "\n".join(lines) + "\n"


def write_budget_tables(out_dir: Path, fractions: list[dict], costs: list[dict], display) -> None:
    """``budget_fractions.csv/.md`` and ``run_costs.csv/.md`` in ``out_dir``."""
    for name, rows, markdown in (
        ("budget_fractions", fractions, fractions_markdown),
        ("run_costs", costs, costs_markdown),
    ):
        columns = list(rows[0]) if rows else ["env", "algorithm"]
        with open(out_dir / f"{name}.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
        (out_dir / f"{name}.md").write_text(markdown(rows, display), encoding="utf-8")
