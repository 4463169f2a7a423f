"""The report's numbers: final sets, HV bounds, indicators of every run, final observations, curves.

The final indicators (Table 1, ranks, tests) are computed on each run's final set with the
chosen returns: ``held-out`` (the non-dominated subset of its held-out returns, the default) or
``training`` (its final front). The per-generation curves exist only for training returns.
"""

from __future__ import annotations

import numpy as np

from ..analysis.indicators import (
    INDICATOR_NAMES,
    HVBounds,
    compute_indicators,
    diverged_rows,
    hv_bounds,
    non_dominated_points,
)
from ..analysis.summary import Observation
from .loading import RunResult

RETURNS = ("held-out", "training")
HV_METHODS = ("bounds", "reference-front")


def final_set(run: RunResult, returns: str) -> np.ndarray:
    """The final set of ``run`` on ``returns``: held-out (non-dominated subset) or training."""
    if returns == "training":
        return run.final_front
    if run.held_out is None:
        raise ValueError(f"{run.path} has no held-out returns")
    return non_dominated_points(run.held_out)


def final_policies(run: RunResult, returns: str) -> np.ndarray:
    """The row of ``front.csv`` (and ``policies.npz``) behind each point of :func:`final_set`."""
    final = final_set(run, returns)
    if returns == "training":
        return np.arange(len(final))
    source = np.asarray(run.held_out, dtype=float)
    return np.array([int(np.flatnonzero((source == row).all(axis=1))[0]) for row in final])


def final_episodes(run: RunResult, returns: str) -> int:
    """The number of episodes behind each return of the final set."""
    episodes = run.episodes if returns == "training" else run.held_out_episodes
    return int(episodes or 1)


def environment_bounds(fronts: list[np.ndarray], episodes: list[int]) -> tuple[HVBounds, int]:
    """HV bounds of one environment from its final sets, and how many points were left out.

    Points that a diverged episode pulled down (:func:`~omopso_rl.analysis.indicators.diverged_rows`)
    are left out, so that one diverged policy does not squash every other front's HV; where
    nothing else is left, the bounds are taken from every point.
    """
    kept, left_out = [], 0
    for front, count in zip(fronts, episodes, strict=True):
        front = np.asarray(front, dtype=float)
        if not len(front):
            continue
        mask = diverged_rows(front, count)
        left_out += int(mask.sum())
        kept.append(front[~mask])
    try:
        return hv_bounds(kept), left_out
    except ValueError:
        return hv_bounds(fronts), 0


def indicator_rows(
    runs: list[RunResult],
    references: dict[str, np.ndarray],
    bounds: dict[str, HVBounds] | None = None,
) -> list[tuple]:
    """(env, algorithm, trial, generation, indicator, value) for every generation of every run.

    Training fronts; HV normalised with ``bounds[env]`` where given, else with the reference
    front.
    """
    rows = []
    for run in runs:
        reference = references[run.env]
        env_bounds = (bounds or {}).get(run.env)
        for generation, front in zip(run.generations, run.fronts, strict=True):
            values = compute_indicators(front, reference, bounds=env_bounds)
            for indicator in INDICATOR_NAMES:
                rows.append(
                    (
                        run.env,
                        run.algorithm,
                        run.trial,
                        int(generation),
                        indicator,
                        values[indicator],
                    )
                )
    return rows


def final_rows(
    runs: list[RunResult],
    finals: dict[tuple, np.ndarray],
    references: dict[str, np.ndarray],
    bounds: dict[str, HVBounds] | None = None,
) -> list[tuple]:
    """(env, algorithm, trial, indicator, value) of every run's final set ``finals[key]``."""
    rows = []
    for run in runs:
        front = finals[(run.env, run.algorithm, run.trial)]
        values = compute_indicators(front, references[run.env], bounds=(bounds or {}).get(run.env))
        rows += [(run.env, run.algorithm, run.trial, i, values[i]) for i in INDICATOR_NAMES]
    return rows


def final_observations(rows: list[tuple]) -> list[Observation]:
    """Each run's indicator values at its last generation."""
    last: dict[tuple, tuple[int, float]] = {}
    for env, algorithm, trial, generation, indicator, value in rows:
        key = (env, algorithm, trial, indicator)
        if key not in last or generation > last[key][0]:
            last[key] = (generation, value)
    return [
        Observation(env, algorithm, trial, indicator, value)
        for (env, algorithm, trial, indicator), (_, value) in last.items()
    ]


CURVE_KEYS = ("generation", "x", "mean", "std", "median", "q1", "q3", "n")


def evolution_curves(rows: list[tuple], runs: list[RunResult], x_axis: str = "generation") -> dict:
    """indicator -> env -> algorithm -> curves across trials, one value per generation.

    The curves are ``generation``, ``x``, ``mean``, ``std``, ``median``, ``q1`` and ``q3`` (25th
    and 75th percentiles: a band that stays inside the indicator's range) and ``n``. ``x`` is the
    generation, or with ``x_axis="evaluations"`` (``"steps"``) the mean cumulative evaluations
    (environment steps: the axis on which an algorithm that learns from steps, such as PGMORL,
    compares with the others).
    """

    def counts(r: RunResult) -> np.ndarray:
        if x_axis == "steps":
            return r.steps if r.steps is not None else np.full(len(r.generations), np.nan)
        return r.evaluations

    evaluations = {
        (r.env, r.algorithm, r.trial, int(g)): e
        for r in runs
        for g, e in zip(r.generations, counts(r), strict=True)
    }
    values: dict[tuple, list[tuple[float, float]]] = {}
    for env, algorithm, trial, generation, indicator, value in rows:
        key = (indicator, env, algorithm, generation)
        values.setdefault(key, []).append(
            (value, evaluations.get((env, algorithm, trial, generation), np.nan))
        )
    curves: dict = {}
    for (indicator, env, algorithm, generation), pairs in sorted(values.items()):
        sample = np.array([v for v, _ in pairs], dtype=float)
        sample = sample[np.isfinite(sample)]
        if not len(sample):
            continue
        evals = np.array([e for _, e in pairs], dtype=float)
        x = float(generation) if x_axis == "generation" else float(np.nanmean(evals))
        curve = (
            curves.setdefault(indicator, {})
            .setdefault(env, {})
            .setdefault(algorithm, {k: [] for k in CURVE_KEYS})
        )
        curve["generation"].append(int(generation))
        curve["x"].append(x)
        curve["mean"].append(float(sample.mean()))
        curve["std"].append(float(sample.std(ddof=1)) if len(sample) > 1 else 0.0)
        q1, median, q3 = np.percentile(sample, [25, 50, 75])
        curve["median"].append(float(median))
        curve["q1"].append(float(q1))
        curve["q3"].append(float(q3))
        curve["n"].append(int(len(sample)))
    return curves


def sample_efficiency(hv_curves: dict, baseline: str) -> list[dict]:
    """Steps each algorithm needs to reach ``baseline``'s final mean HV, per environment.

    ``hv_curves`` is the HV part of :func:`evolution_curves` with ``x_axis="steps"``
    (env -> algorithm -> curves). For every other algorithm, ``steps`` is the mean cumulative
    environment steps at its first generation whose mean HV over trials reaches the target
    (no interpolation), and ``fraction`` is that over the baseline's steps at its last
    generation; both are None where the algorithm never reaches the target.
    """
    rows = []
    for env, per in hv_curves.items():
        if baseline not in per:
            continue
        base = per[baseline]
        target, base_steps = base["mean"][-1], base["x"][-1]
        for algorithm, curve in per.items():
            if algorithm == baseline:
                continue
            reached = [i for i, m in enumerate(curve["mean"]) if m >= target]
            steps = float(curve["x"][reached[0]]) if reached else None
            fraction = (
                steps / base_steps
                if steps is not None and np.isfinite(steps) and base_steps > 0
                else None
            )
            rows.append(
                {
                    "env": env,
                    "algorithm": algorithm,
                    "baseline": baseline,
                    "target_hv": float(target),
                    "baseline_steps": float(base_steps),
                    "generation": int(curve["generation"][reached[0]]) if reached else None,
                    "steps": steps,
                    "fraction": fraction,
                    "final_hv": float(curve["mean"][-1]),
                }
            )
    return rows
