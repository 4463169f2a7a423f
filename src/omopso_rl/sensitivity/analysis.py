"""The responses of a sensitivity analysis's runs and its indices (SALib's analysers).

- Design: drawn by :mod:`.design` (integer parameters are rounded when a run is made; the
  analysers get the design as drawn).
- Responses, per problem: every final set of the analysis (all algorithms, design points and
  replicates) on held-out returns where every run of the problem has them (training returns
  otherwise, e.g. on a test problem), as maximised objectives. Their union gives the HV bounds
  (best and worst value of each objective, points pulled down by diverged episodes left out;
  reference point 1.1, :mod:`omopso_rl.analysis.indicators`) and the reference front for IGD+. The
  response of a design point is the mean over its replicates.
- Indices: ``SALib.analyze.morris`` (μ, μ*, σ, μ*'s bootstrap confidence; with two or more
  replicates also the noise floor, the μ* that the runs' seed-to-seed noise alone would give:
  :func:`noise_floor`) or
  ``SALib.analyze.sobol`` (S1, ST and their confidence), per algorithm, problem and response,
  with the confidence level 0.95 and 1000 bootstrap resamples.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from SALib.analyze import morris, sobol

from ..analysis.indicators import (
    bounded_hypervolume,
    igd_plus,
    non_dominated_points,
    reference_front,
)
from ..core.seeding import derive_seed
from ..core.testproblems import maximised
from ..report.indicator_values import environment_bounds
from ..run.folder import RunRecord, load_run
from .model import Job, Sensitivity

RESPONSES = ("hv", "igd_plus")
CONFIDENCE = 0.95
RESAMPLES = 1000
SALIB_MORRIS = ("mu_star", "mu_star_conf", "sigma", "mu")
MORRIS_COLUMNS = (*SALIB_MORRIS, "noise_floor")
SOBOL_COLUMNS = ("S1", "S1_conf", "ST", "ST_conf")


def index_columns(method: str) -> tuple[str, ...]:
    return MORRIS_COLUMNS if method == "morris" else SOBOL_COLUMNS


# --------------------------------------------------------------------------------------------
# Responses


@dataclass
class Responses:
    """Each finished run's responses, and the normalisation they were computed with."""

    rows: list[dict]  # algorithm, problem, point, replicate, seed, hv, igd_plus
    missing: list[Job]  # jobs without a run folder
    returns: dict[str, str] = field(default_factory=dict)  # problem -> "held-out" / "training"
    normalisation: dict[str, dict] = field(default_factory=dict)  # problem -> bounds, front size

    def values(self, sensitivity: Sensitivity, algorithm: str, problem: str, response: str):
        """(points, replicates): the response of every run; NaN where a run is missing."""
        assert sensitivity.design is not None  # a loaded analysis has its design drawn
        values = np.full((len(sensitivity.design), sensitivity.replicates), np.nan)
        for row in self.rows:
            if row["algorithm"] == algorithm and row["problem"] == problem:
                values[row["point"], row["replicate"]] = row[response]
        return values

    def mean(self, sensitivity: Sensitivity, algorithm: str, problem: str, response: str):
        """The response of every design point (mean over replicates); NaN where a run is missing."""
        return self.values(sensitivity, algorithm, problem, response).mean(axis=1)


def noise_floor(values: np.ndarray, levels: int) -> float:
    """The μ* that a parameter without any effect would get from the runs' noise alone (Morris).

    ``values``: (points, replicates). With σ the pooled standard deviation across replicates,
    a null parameter's elementary effect is the difference of two means of ``R`` replicates
    over the step ``Δ = levels / (2 (levels - 1))``, so that ``E|EE| = 2 σ / (Δ √(π R))``.
    NaN with one replicate (no estimate of σ).
    """
    points, replicates = values.shape
    if replicates < 2:
        return float("nan")
    sigma = float(np.sqrt(np.mean(np.var(values, axis=1, ddof=1))))
    delta = levels / (2.0 * (levels - 1))
    return float(2.0 * sigma / (delta * np.sqrt(np.pi * replicates)))


def final_set(record, returns: str) -> np.ndarray:
    """A run's final set as maximised objectives: held-out (non-dominated) or training."""
    points = record.held_out if returns == "held-out" else record.front
    return non_dominated_points(maximised(points, record.config))


def compute_responses(sensitivity: Sensitivity, out: Path) -> Responses:
    """HV and IGD+ of every finished run of the analysis (see the module docstring)."""
    out = Path(out)
    records: dict[Job, RunRecord] = {}
    missing: list[Job] = []
    for job in sensitivity.jobs():
        folder = job.folder(out)
        if (folder / "config.json").is_file():
            records[job] = load_run(folder)
        else:
            missing.append(job)
    rows: list[dict] = []
    returns: dict[str, str] = {}
    normalisation: dict[str, dict] = {}
    for problem in sensitivity.problems:
        jobs = [job for job in records if job.problem == problem]
        if not jobs:
            continue
        held_out = all(records[job].held_out is not None for job in jobs)
        returns[problem] = "held-out" if held_out else "training"
        finals = {job: final_set(records[job], returns[problem]) for job in jobs}
        episodes = [
            (records[job].config.get("held_out") or {}).get("episodes", 1)
            if held_out
            else records[job].config.get("episodes", 1)
            for job in jobs
        ]
        bounds, left_out = environment_bounds([finals[job] for job in jobs], episodes)
        reference = reference_front(finals.values())
        normalisation[problem] = {
            "returns": returns[problem],
            "best": bounds.best.tolist(),
            "worst": bounds.worst.tolist(),
            "reference_point": bounds.reference_point.tolist(),
            "reference_front_size": int(len(reference)),
            "diverged_points_left_out": int(left_out),
            "objective_names": list(records[jobs[0]].objective_names),
        }
        for job in jobs:
            rows.append(
                {
                    "algorithm": job.algorithm,
                    "problem": job.problem,
                    "point": job.point,
                    "replicate": job.replicate,
                    "seed": job.seed,
                    "hv": bounded_hypervolume(finals[job], bounds),
                    "igd_plus": igd_plus(finals[job], reference),
                }
            )
    order = {job: i for i, job in enumerate(sensitivity.jobs())}
    key = {(j.algorithm, j.problem, j.point, j.replicate): i for j, i in order.items()}
    rows.sort(key=lambda r: key[(r["algorithm"], r["problem"], r["point"], r["replicate"])])
    return Responses(rows, missing, returns, normalisation)


# --------------------------------------------------------------------------------------------
# Indices


def analyse(sensitivity: Sensitivity, responses: Responses) -> tuple[list[dict], list[str]]:
    """One row per algorithm, problem, response and parameter with the method's indices, and
    a note for each (algorithm, problem, response) that could not be analysed."""
    rows, notes = [], []
    for algorithm in sensitivity.algorithms:
        for problem in sensitivity.problems:
            for response in RESPONSES:
                values = responses.values(sensitivity, algorithm, problem, response)
                Y = values.mean(axis=1)
                if not np.isfinite(Y).all():
                    notes.append(
                        f"{algorithm} on {problem}, {response}: {int((~np.isfinite(Y)).sum())} "
                        f"of {len(Y)} design points have no finite response"
                    )
                    continue
                indices = _indices(
                    sensitivity,
                    Y,
                    derive_seed(sensitivity.seed, "analysis", algorithm, problem, response),
                )
                extra = {}
                if sensitivity.method == "morris":
                    extra["noise_floor"] = noise_floor(values, sensitivity.levels)
                for i, name in enumerate(sensitivity.names):
                    rows.append(
                        {
                            "algorithm": algorithm,
                            "problem": problem,
                            "response": response,
                            "parameter": name,
                            **{c: float(v[i]) for c, v in indices.items()},
                            **extra,
                        }
                    )
    return rows, notes


def _indices(sensitivity: Sensitivity, Y: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    problem = sensitivity.salib_problem
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        if sensitivity.method == "morris":
            result = morris.analyze(
                problem,
                sensitivity.design,
                Y,
                num_resamples=RESAMPLES,
                conf_level=CONFIDENCE,
                num_levels=sensitivity.levels,
                seed=seed,
            )
        else:
            result = sobol.analyze(
                problem,
                Y,
                calc_second_order=False,
                num_resamples=RESAMPLES,
                conf_level=CONFIDENCE,
                seed=seed,
            )
    columns = SALIB_MORRIS if sensitivity.method == "morris" else SOBOL_COLUMNS
    # SALib returns masked arrays for some indices; a masked or undefined value (e.g. Sobol
    # indices of a constant response) becomes NaN.
    return {c: np.ma.filled(np.ma.asarray(result[c], dtype=float), np.nan) for c in columns}


def main_effects(sensitivity: Sensitivity, responses: Responses) -> list[dict]:
    """The mean response at each value of each parameter, over the design points that have it.

    Morris designs hold each parameter at ``levels`` values; a Sobol design's values are
    grouped into quartiles (``value`` = the quartile's mean). A crude but direct reading of
    which end of a range a response prefers, beside the indices.
    """
    rows = []
    design = sensitivity.design
    assert design is not None  # a loaded analysis has its design drawn
    for algorithm in sensitivity.algorithms:
        for problem in sensitivity.problems:
            for response in RESPONSES:
                Y = responses.mean(sensitivity, algorithm, problem, response)
                for j, parameter in enumerate(sensitivity.parameters):
                    x = design[:, j]
                    if sensitivity.method == "morris":
                        groups = np.unique(np.round(x, 12), return_inverse=True)[1]
                    else:
                        edges = np.quantile(x, [0.25, 0.5, 0.75])
                        groups = np.searchsorted(edges, x, side="right")
                    for group in np.unique(groups):
                        chosen = (groups == group) & np.isfinite(Y)
                        if not chosen.any():
                            continue
                        rows.append(
                            {
                                "algorithm": algorithm,
                                "problem": problem,
                                "response": response,
                                "parameter": parameter.name,
                                "value": float(np.mean([parameter.value(v) for v in x[chosen]])),
                                "mean": float(Y[chosen].mean()),
                                "points": int(chosen.sum()),
                            }
                        )
    return rows
