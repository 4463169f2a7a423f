"""The report's numbers, computed from the loaded runs without writing anything.

:func:`compute` takes a :class:`~omopso_rl.report.loading.StudyRuns` and gives every number the
report writes (:class:`ReportNumbers`): the reference fronts and HV bounds, the indicators of
every generation and of every final set, Table 1's statistics and Table 2's, the evolution
curves, the sample efficiency, the budget fractions and run costs, and the best trial of each
algorithm with the policies behind its points. :mod:`omopso_rl.report.files` writes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis.indicators import (
    HV_REFERENCE_POINT,
    HVBounds,
    normalisation_bounds,
    reference_front,
)
from ..analysis.summary import Observation, summarise
from ..core.errors import UserError
from . import utility_table as utility
from .budget import budget_fractions, round_points, run_costs
from .format import returns_decimals
from .indicator_values import (
    environment_bounds,
    evolution_curves,
    final_episodes,
    final_policies,
    final_rows,
    final_set,
    indicator_rows,
    sample_efficiency,
)
from .loading import RunResult, StudyRuns, Warn, safe_name
from .protocol_table import absolute_rows, protocol_rows, reference_points
from .protocols import DEFAULT_PROTOCOL, PROTOCOLS, Protocol
from .worst_runs import worst_runs

Key = tuple[str, str, str]  # (env, algorithm, trial)
# What the figures show (their notes on the page say so too).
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


@dataclass(frozen=True)
class ReportNumbers:
    """Everything the report writes, as numbers (no file is written to make them)."""

    x_axis: str
    returns: str
    runs: list[RunResult]  # the runs shown: those of environments with a finite final set
    objective_names: dict[str, list[str]]
    finals: dict[Key, np.ndarray]  # each run's final set on the returns shown
    references: dict[str, np.ndarray]  # env -> reference front on the returns shown
    training_references: dict[str, np.ndarray]  # env -> reference front of the training fronts
    indicator_rows: list[tuple]  # HV, IGD+, GD+ of every generation (training returns)
    generation_utility: list[tuple]  # EUM and cardinality of every generation
    final_rows: list[tuple]  # HV, IGD+, GD+ of every final set
    utility_rows: list[tuple]  # EUM and cardinality of every final set
    absolute_rows: list[tuple]  # the absolute HV of every final set at its reference point
    observations: list[Observation]  # the final rows, as the statistics take them
    summary: dict  # Table 1: statistics, returns shown, HV normalisation
    utility: dict  # Table 2 (:func:`~omopso_rl.report.utility_table.utility_summary`)
    curves: dict  # Figure 2's curves on the x axis asked for
    efficiency: list[dict]
    fractions: list[dict]
    costs: list[dict]
    rounds: list[dict]  # the indicators at PGMORL's evaluation rounds ([] without PGMORL)
    best: dict  # env -> algorithm -> (trial, final set) of its best trial
    policies: dict  # env -> algorithm -> the row of front.csv behind each point of ``best``
    details: dict  # the summary's other entries: trials, skipped runs, reference fronts, ...
    worst: list[dict]  # each algorithm's worst run per environment (:mod:`.worst_runs`)
    protocol: Protocol = PROTOCOLS[DEFAULT_PROTOCOL]
    reference_points: dict = field(default_factory=dict)  # env -> {"point", "source"}
    protocol_rows: list[dict] = field(default_factory=list)  # protocol.csv's rows


def _reference_info(
    references: dict[str, np.ndarray], names: dict[str, list[str]], folder: str
) -> dict:
    info = {}
    for env, reference in references.items():
        ideal, nadir = normalisation_bounds(reference)
        info[env] = {
            "objective_names": names[env],
            "size": int(len(reference)),
            "ideal": ideal,
            "nadir": nadir,
            "file": f"{folder}/{safe_name(env)}.csv",
            "returns_decimals": returns_decimals(reference),
        }
    return info


def _bounds_info(bounds: dict[str, HVBounds], left_out: dict[str, int]) -> dict:
    return {
        env: {
            "best": b.best,
            "worst": b.worst,
            "reference_point": b.reference_point,
            "diverged_points_left_out": left_out[env],
        }
        for env, b in bounds.items()
    }


def _references(
    study: StudyRuns, finals: dict[Key, np.ndarray], warn: Warn
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """env -> reference front on the returns shown, and of the training fronts; an
    environment without a finite point in any final set is left out with a warning."""
    references: dict[str, np.ndarray] = {}
    training: dict[str, np.ndarray] = {}
    for env in dict.fromkeys(r.env for r in study.runs):
        env_runs = [r for r in study.runs if r.env == env]
        try:
            reference = reference_front(finals[(r.env, r.algorithm, r.trial)] for r in env_runs)
            training[env] = reference_front(r.final_front for r in env_runs)
            references[env] = reference
        except ValueError:
            training.pop(env, None)
            warn(f"leaving out {env}: no finite point in any final set")
    return references, training


def _bounds(
    runs: list[RunResult], finals: dict[Key, np.ndarray], returns: str, envs: list[str]
) -> tuple[dict, dict, dict, dict]:
    """HV bounds per environment on the returns shown and on training returns, and how many
    diverged points each left out."""
    bounds: dict[str, HVBounds] = {}
    training_bounds: dict[str, HVBounds] = {}
    left_out: dict[str, int] = {}
    training_left_out: dict[str, int] = {}
    for env in envs:
        env_runs = [r for r in runs if r.env == env]
        bounds[env], left_out[env] = environment_bounds(
            [finals[(r.env, r.algorithm, r.trial)] for r in env_runs],
            [final_episodes(r, returns) for r in env_runs],
        )
        training_bounds[env], training_left_out[env] = environment_bounds(
            [r.final_front for r in env_runs],
            [final_episodes(r, "training") for r in env_runs],
        )
    return bounds, left_out, training_bounds, training_left_out


def compute(
    study: StudyRuns,
    x_axis: str,
    returns: str,
    hv: str,
    reference_algorithm: str | None,
    warn: Warn,
    protocol: Protocol = PROTOCOLS[DEFAULT_PROTOCOL],
    ref_points: dict | None = None,
) -> ReportNumbers:
    """Every number of the report of ``study`` (see :func:`~omopso_rl.report.build_report`
    for the options); ``ref_points``: env -> the reference point that replaces the
    protocol's declared one."""
    objective_names: dict[str, list[str]] = {}
    for run in study.runs:
        objective_names.setdefault(run.env, run.objective_names)
    finals = {(r.env, r.algorithm, r.trial): final_set(r, returns) for r in study.runs}
    references, training_references = _references(study, finals, warn)
    runs = [r for r in study.runs if r.env in references]
    if not runs:
        raise UserError(f"no run under {study.results_dir} has a finite final set")
    bounds, left_out, training_bounds, training_left_out = (
        _bounds(runs, finals, returns, list(references)) if hv == "bounds" else ({}, {}, {}, {})
    )

    rows = indicator_rows(runs, training_references, training_bounds or None)
    generation_utility = utility.generation_rows(runs)
    finals_rows = final_rows(runs, finals, references, bounds or None)
    utility_rows = utility.final_rows(runs, finals)
    points = reference_points(runs, objective_names, protocol, ref_points or {})
    absolute = absolute_rows(runs, finals, points)
    observations = [Observation(*row) for row in finals_rows]
    summary = summarise(
        observations,
        reference=reference_algorithm,
        test=study.test,
        paired=study.paired,
        order=study.order,
    )
    reference_algorithm = summary["reference_algorithm"]
    if "reference_note" in summary:
        warn(summary["reference_note"])
    if protocol.discounted and returns != "training":
        summary["discount"] = protocol.gamma
    summary.update(
        returns=returns,
        held_out_episodes=study.held_out_episodes,
        hv_normalisation={
            "method": hv,
            "reference_point": HV_REFERENCE_POINT if hv == "bounds" else 0.0,
            "bounds": _bounds_info(bounds, left_out),
        },
    )
    curves = evolution_curves(rows, runs, x_axis)
    step_curves = curves if x_axis == "steps" else evolution_curves(rows, runs, "steps")
    efficiency = sample_efficiency(step_curves.get("hv", {}), reference_algorithm)
    generation_indicators = [*rows, *generation_utility]
    fractions, costs = budget_fractions(generation_indicators, runs), run_costs(runs)
    rounds = round_points(generation_indicators, runs)
    table_2 = utility.utility_summary(
        utility_rows, reference_algorithm, summary, objective_names, absolute, points
    )

    best = best_trial_fronts(runs, observations, finals)
    by_key = {(r.env, r.algorithm, r.trial): r for r in runs}
    policies = {
        env: {a: final_policies(by_key[(env, a, t)], returns) for a, (t, _) in per.items()}
        for env, per in best.items()
    }
    worst = worst_runs(observations, utility_rows, summary["algorithms"], returns)
    trials: dict[str, dict[str, list[str]]] = {}
    for run in runs:
        trials.setdefault(run.env, {}).setdefault(run.algorithm, []).append(run.trial)
    evolution = {
        "x_axis": x_axis,
        "line": CENTRE,
        "band": BAND,
        "returns": "training",
        "curves": curves,
    }
    if returns != "training":
        evolution["reference_fronts"] = _reference_info(
            training_references, objective_names, "reference_fronts/training"
        )
    if hv == "bounds":
        evolution["hv_bounds"] = _bounds_info(training_bounds, training_left_out)
    details = {
        "results_dir": str(study.results_dir),
        "n_runs": len(runs),
        "trials": trials,
        "skipped_runs": [{"path": p, "reason": r} for p, r in study.skipped],
        "reference_fronts": _reference_info(references, objective_names, "reference_fronts"),
        "evolution": evolution,
        "sample_efficiency": efficiency,
        "budget_fractions": fractions,
        "run_costs": costs,
        **({"pgmorl_rounds": rounds} if rounds else {}),
        "front_figures": FRONT_SOURCE,
        "protocol": {
            "name": protocol.name,
            "description": protocol.description,
            "gamma": protocol.gamma,
            "reference_points": points,
        },
        "worst_runs": worst,
    }
    return ReportNumbers(
        x_axis=x_axis,
        returns=returns,
        runs=runs,
        objective_names=objective_names,
        finals=finals,
        references=references,
        training_references=training_references,
        indicator_rows=rows,
        generation_utility=generation_utility,
        final_rows=finals_rows,
        utility_rows=utility_rows,
        absolute_rows=absolute,
        observations=observations,
        summary=summary,
        utility=table_2,
        curves=curves,
        efficiency=efficiency,
        fractions=fractions,
        costs=costs,
        rounds=rounds,
        best=best,
        policies=policies,
        details=details,
        protocol=protocol,
        reference_points=points,
        protocol_rows=protocol_rows(runs, objective_names, protocol, points, returns),
        worst=worst,
    )
