"""The indicators at fractions of the step budget, and what each algorithm's runs cost.

Where one algorithm learns from steps (PGMORL) and the others from whole evaluations, the
question a reader asks is *when* one passes the other. ``budget_fractions`` answers it on one
axis, environment steps: for each environment the budget is the largest number of steps any of
its runs spent (the equal budget of the study), and at 10 %, 25 %, 50 % and 100 % of it each
run's value is the indicator of its front after its last generation whose cumulative steps do
not exceed that share (training returns, as in ``indicators.csv``). A run that spent more than
the share on its first generation has no value there.

PGMORL measures its front only at its evaluation rounds (before training, after the warm-up,
after each generation), so between two rounds the fractions show its last measured front.
``round_points`` answers the question at the steps where it did measure: each algorithm's
value at each of PGMORL's rounds, by the same rule.

``run_costs`` is each algorithm's mean wall time per run and the steps per second it ran at.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..analysis.summary import order_algorithms, order_environments
from .loading import RunResult

FRACTIONS = (0.1, 0.25, 0.5, 1.0)
# Indicators reported at each fraction (those present in the indicator rows).
FRACTION_INDICATORS = ("hv", "eum")
# The algorithm whose evaluation rounds ``round_points`` reports the others at.
ROUND_ALGORITHM = "pgmorl"
ROUNDS_FILE = f"{ROUND_ALGORITHM}_rounds"  # its table's file stem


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
    value, present = _indicator_values(rows, indicators)
    budgets = environment_budgets(runs)
    groups = _groups(runs)
    table = []
    for env, algorithm in _in_order(groups):
        budget = budgets.get(env, np.nan)
        for fraction in fractions:
            row: dict = {
                "env": env,
                "algorithm": algorithm,
                "fraction": float(fraction),
                "steps": float(fraction * budget) if np.isfinite(budget) else None,
            }
            row.update(_values_at(groups[(env, algorithm)], fraction * budget, value, present))
            table.append(row)
    return table


def round_points(
    rows: Iterable[tuple],
    runs: Sequence[RunResult],
    algorithm: str = ROUND_ALGORITHM,
    indicators: Sequence[str] = FRACTION_INDICATORS,
) -> list[dict]:
    """Each algorithm's indicators at the steps of ``algorithm``'s evaluation rounds.

    Per environment where ``algorithm`` ran, its rounds are the distinct cumulative steps of
    its runs' generations (PGMORL's schedule puts them at the same steps in every trial); at
    each, every algorithm's value is taken as in :func:`budget_fractions`. Empty without it.
    """
    value, present = _indicator_values(rows, indicators)
    budgets = environment_budgets(runs)
    groups = _groups(runs)
    table = []
    for env in order_environments({e for e, a in groups if a == algorithm}):
        rounds = {
            float(s)
            for run in groups[(env, algorithm)]
            if run.steps is not None
            for s in run.steps
            if np.isfinite(s)
        }
        budget = budgets.get(env, np.nan)
        for steps in sorted(rounds):
            for key in _in_order(k for k in groups if k[0] == env):
                row: dict = {
                    "env": env,
                    "steps": float(steps),
                    "fraction": float(steps / budget) if np.isfinite(budget) else None,
                    "algorithm": key[1],
                }
                row.update(_values_at(groups[key], steps, value, present))
                table.append(row)
    return table


def _indicator_values(rows: Iterable[tuple], indicators: Sequence[str]) -> tuple[dict, list[str]]:
    """The indicator rows keyed by (env, algorithm, trial, generation, indicator), and which
    of ``indicators`` they hold."""
    value = {
        (env, algorithm, trial, int(generation), indicator): float(v)
        for env, algorithm, trial, generation, indicator, v in rows
        if indicator in indicators
    }
    return value, [i for i in indicators if any(key[4] == i for key in value)]


def _groups(runs: Iterable[RunResult]) -> dict[tuple[str, str], list[RunResult]]:
    groups: dict[tuple[str, str], list[RunResult]] = {}
    for run in runs:
        groups.setdefault((run.env, run.algorithm), []).append(run)
    return groups


def _values_at(members: list[RunResult], steps: float, value: dict, present: list[str]) -> dict:
    """Mean, std and count over ``members`` of each indicator at their last generation within
    ``steps``."""
    out: dict = {}
    for indicator in present:
        sample = []
        for run in members:
            generation = generation_at(run, steps)
            if generation is None:
                continue
            v = value.get((run.env, run.algorithm, run.trial, generation, indicator), np.nan)
            if np.isfinite(v):
                sample.append(v)
        out[f"{indicator}_mean"] = float(np.mean(sample)) if sample else None
        out[f"{indicator}_std"] = float(np.std(sample, ddof=1)) if len(sample) > 1 else None
        out[f"{indicator}_n"] = len(sample)
    return out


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


def rounds_markdown(rows: list[dict], display=str) -> str:
    """One table per environment: each algorithm's values at each of PGMORL's rounds."""
    indicators = [i for i in FRACTION_INDICATORS if rows and f"{i}_mean" in rows[0]]
    parts = [
        f"Mean ± std over trials of each indicator (training returns) at the steps where "
        f"{display(ROUND_ALGORITHM)} measured its front (its evaluation rounds), each algorithm "
        "at its last generation within them; – where no run had a front by then.\n"
    ]
    for env in dict.fromkeys(r["env"] for r in rows):
        mine = [r for r in rows if r["env"] == env]
        points = list(dict.fromkeys((r["steps"], r["fraction"]) for r in mine))
        head = ["algorithm"] + [
            f"{i.upper()} at {steps:,.0f} steps"
            + ("" if fraction is None else f" ({fraction:.0%})")
            for i in indicators
            for steps, fraction in points
        ]
        lines = [f"### {env}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        keyed = {(r["algorithm"], r["steps"]): r for r in mine}
        for algorithm in dict.fromkeys(r["algorithm"] for r in mine):
            cells = [display(algorithm)]
            for indicator in indicators:
                for steps, _ in points:
                    r = keyed[(algorithm, steps)]
                    mean, std = r[f"{indicator}_mean"], r[f"{indicator}_std"]
                    cells.append(
                        ("–" if mean is None else _number(mean))
                        + ("" if std is None else f" ± {_number(std)}")
                    )
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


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


def write_budget_tables(
    out_dir: Path,
    fractions: list[dict],
    costs: list[dict],
    display,
    rounds: Sequence[dict] = (),
) -> None:
    """``budget_fractions.csv/.md`` and ``run_costs.csv/.md`` in ``out_dir``, and
    ``pgmorl_rounds.csv/.md`` where there are ``rounds``."""
    tables = [
        ("budget_fractions", fractions, fractions_markdown),
        ("run_costs", costs, costs_markdown),
    ]
    if rounds:
        tables.append((ROUNDS_FILE, list(rounds), rounds_markdown))
    for name, rows, markdown in tables:
        columns = list(rows[0]) if rows else ["env", "algorithm"]
        with open(out_dir / f"{name}.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
        (out_dir / f"{name}.md").write_text(markdown(rows, display), encoding="utf-8")
