"""The report's figures: fronts (Fig. 1), indicator evolution (Fig. 2), CD diagrams (Fig. 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.indicators import INDICATOR_LABELS
from ..analysis.plots import (
    plot_critical_difference,
    plot_fronts_overlay,
    plot_indicator_evolution,
)
from ..analysis.summary import Observation, order_algorithms
from .loading import RunResult, safe_name

FRONT_SOURCE = "best trial (highest final HV) of each algorithm"
CENTRE = "median across trials"
BAND = "interquartile range across trials (25th to 75th percentile)"


def best_trial_fronts(
    runs: list[RunResult],
    observations: list[Observation],
    finals: dict[tuple, np.ndarray] | None = None,
) -> dict:
    """env -> algorithm -> (trial, final set) of the trial with the highest final HV.

    ``finals`` maps (env, algorithm, trial) to the final set shown (default: training fronts).
    """
    final_hv = {(o.env, o.algorithm, o.trial): o.value for o in observations if o.indicator == "hv"}
    best: dict[str, dict[str, tuple[str, np.ndarray, float]]] = {}
    for run in runs:
        key = (run.env, run.algorithm, run.trial)
        hv = final_hv.get(key, -np.inf)
        front = run.final_front if finals is None else finals[key]
        current = best.setdefault(run.env, {}).get(run.algorithm)
        if current is None or hv > current[2]:
            best[run.env][run.algorithm] = (run.trial, front, hv)
    return {env: {a: (t, f) for a, (t, f, _) in per.items()} for env, per in best.items()}


def draw_figures(
    out_dir: Path,
    summary: dict,
    runs: list[RunResult],
    observations: list[Observation],
    references: dict[str, np.ndarray],
    objective_names: dict[str, list[str]],
    curves: dict,
    x_axis: str,
    finals: dict[tuple, np.ndarray] | None = None,
) -> dict:
    """Draw every figure; returns {"fronts": {env: stem}, "evolution": {...}, "cd": {...}}."""
    figures_dir = out_dir / "figures"
    written: dict[str, dict[str, str]] = {"fronts": {}, "evolution": {}, "cd": {}}
    best = best_trial_fronts(runs, observations, finals)
    for env in summary["environments"]:
        per_algorithm = best.get(env, {})
        fronts = {
            a: per_algorithm[a][1] for a in order_algorithms(per_algorithm, summary["algorithms"])
        }
        stem = figures_dir / f"fronts_{safe_name(env)}"
        plot_fronts_overlay(
            fronts,
            objective_names[env],
            stem,
            title=f"{env}: final fronts ({summary.get('returns', 'training')} returns), "
            "best trial by HV",
            reference_front=references[env],
        )
        written["fronts"][env] = str(stem.relative_to(out_dir))
        panels = {}
        for indicator in summary["indicators"]:
            per = curves.get(indicator, {}).get(env, {})
            panels[indicator] = {
                a: (per[a]["x"], per[a]["median"], per[a]["q1"], per[a]["q3"])
                for a in order_algorithms(per, summary["algorithms"])
            }
        stem = figures_dir / f"evolution_{safe_name(env)}"
        plot_indicator_evolution(panels, stem, xlabel=x_axis, title=f"{env} (training returns)")
        written["evolution"][env] = str(stem.relative_to(out_dir))
    for name in [*summary["indicators"], "overall"]:
        analysis = summary[name]
        if not analysis["average_ranks"]:
            continue
        label = INDICATOR_LABELS.get(name, "Overall")
        title = f"{label} ({analysis['n_blocks']} blocks)"
        if analysis.get("descriptive"):
            title = f"{label}, descriptive ({analysis['n_blocks']} blocks, not independent: no CD)"
        elif summary.get("paired"):
            title = f"{label} ({analysis['n_blocks']} environment × trial blocks)"
        stem = figures_dir / f"cd_{name}"
        plot_critical_difference(
            analysis["average_ranks"],
            analysis["critical_difference"],
            stem,
            title=title,
        )
        written["cd"][name] = str(stem.relative_to(out_dir))
    return written
