"""The report of a study: reference fronts, indicators, the paper's table, ranks and tests, figures.

``build_report(results_dir, out_dir)`` reads every complete run folder under ``results_dir``
(grouped by the config's ``env_id``, ``algorithm`` and ``trial``) and writes into ``out_dir``:

- ``reference_fronts/<env>.csv``: the non-dominated union of every run's final set;
- ``final_indicators.csv``: HV, IGD+ and GD+ of every run's final set (long form), on the
  returns the report shows: held-out (default) or training (``returns``);
- ``indicators.csv``: HV, IGD+ and GD+ of every run at every generation, on training returns;
- ``ranks.md``: average ranks, Friedman test and Nemenyi CD per indicator and pooled;
- ``table_utility.md``, ``.tex``, ``.csv``, ``ranks_utility.md``, ``eum_weights/<env>.csv``:
  Table 2, the expected utility metric (EUM) and the front's cardinality with the statistics
  of Table 1, on the same returns (:mod:`omopso_rl.report.utility`); their rows also join
  ``indicators.csv`` and ``final_indicators.csv``;
- ``table.md``, ``table.tex``, ``table.csv``: Table 1 (final sets, mean ± std, best and
  second marks, rank-sum arrows of the reference algorithm against each other one);
- ``sample_efficiency.csv``, ``sample_efficiency.md``: the environment steps each algorithm needs
  to reach the reference algorithm's final mean HV (training returns, per generation), as a
  fraction of the reference algorithm's steps;
- ``budget_fractions.csv``, ``budget_fractions.md``: HV (and EUM) of each algorithm at 10 %,
  25 %, 50 % and 100 % of the environment's step budget; ``run_costs.csv``, ``run_costs.md``:
  wall time per run and steps per second (:mod:`omopso_rl.report.budget`);
- ``figures/``: fronts per environment (Fig. 1), indicator evolution (Fig. 2), CD diagrams
  (Fig. 3), each as PNG and SVG;
- ``summary.json``: every number above; ``index.html``: one page showing it all, with an
  interactive front per environment (plotly, its JavaScript in ``plotly.min.js``);
- with ``videos=True``, ``videos/<env>/<algorithm>_trial<t>/``: videos of the extremes and the
  knee of each algorithm's best trial (:mod:`omopso_rl.render`), played from the page.

A corrupt run folder is skipped with a warning (and listed in summary.json and index.html);
nothing under ``results_dir`` is changed.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..indicators import HV_REFERENCE_POINT, HVBounds, normalisation_bounds, reference_front
from ..locks import sibling_lock
from ..opengl import check_opengl
from ..outputs import REPORT_FOLDER, building, check_output, remove_leftovers, writing
from ..plots import display_name
from ..render import Rendering, check_video_writer
from ..statistics import REFERENCE_ALGORITHM, TESTS, Observation, json_ready, summarise
from . import utility
from .budget import budget_fractions, run_costs, write_budget_tables
from .figures import BAND, CENTRE, FRONT_SOURCE, best_trial_fronts, draw_figures
from .format import returns_decimals
from .interactive import front_html, write_plotly_js
from .loading import (
    RunResult,
    Warn,
    choose_test,
    load_results,
    require_held_out,
    safe_name,
    warn_stderr,
)
from .numbers import (
    HV_METHODS,
    RETURNS,
    environment_bounds,
    evolution_curves,
    final_episodes,
    final_observations,
    final_policies,
    final_rows,
    final_set,
    indicator_rows,
    sample_efficiency,
)
from .page import write_index
from .provenance import provenance, write_provenance
from .tables import (
    EFFICIENCY_FIELDS,
    efficiency_markdown,
    format_number,
    ranks_markdown,
    table_latex,
    table_markdown,
    table_rows,
    write_table_csv,
)
from .videos import REPORT_RENDERING, render_videos

__all__ = [
    "RunResult",
    "best_trial_fronts",
    "build_report",
    "efficiency_markdown",
    "evolution_curves",
    "final_observations",
    "final_rows",
    "format_number",
    "indicator_rows",
    "load_results",
    "table_latex",
    "table_markdown",
    "table_rows",
    "write_index",
    "write_table_csv",
]

X_AXES = ("generation", "evaluations", "steps")


def _write_fronts(folder: Path, fronts: dict[str, np.ndarray], names: dict[str, list[str]]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for env, front in fronts.items():
        with open(folder / f"{safe_name(env)}.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(names[env])
            writer.writerows([repr(float(v)) for v in row] for row in front)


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


def _write_efficiency(out_dir: Path, rows: list[dict]) -> None:
    with open(out_dir / "sample_efficiency.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=EFFICIENCY_FIELDS)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    (out_dir / "sample_efficiency.md").write_text(efficiency_markdown(rows), encoding="utf-8")


def build_report(
    results_dir: str | Path,
    out_dir: str | Path,
    x_axis: str = "generation",
    warn: Warn = warn_stderr,
    returns: str = "held-out",
    hv: str = "bounds",
    reference_algorithm: str = REFERENCE_ALGORITHM,
    videos: bool = False,
    video_rendering: Rendering | None = None,
    progress: bool = True,
    test: str | None = None,
    force: bool = True,
    command: list[str] | None = None,
) -> dict:
    """Write the whole report of the runs under ``results_dir`` into ``out_dir``; return summary.

    ``returns``: ``"held-out"`` (each run's final set re-evaluated on held-out episodes; every
    run must have them) or ``"training"``. ``hv``: ``"bounds"`` (normalised with the bounds of
    every final set of the environment, reference point 1.1) or ``"reference-front"``.
    ``reference_algorithm``: the algorithm whose tests against the others give Table 1's arrows;
    ``test``: ``"rank-sum"`` or ``"signed-rank"`` (paired by trial, only for a paired study);
    None: the signed-rank test for a paired study, the rank-sum test otherwise.
    ``videos``: also render the extremes and the knee of each algorithm's best trial (with
    ``video_rendering``, default :data:`REPORT_RENDERING`); without OpenGL this fails at once,
    in one line, before anything is written, as it does without imageio-ffmpeg.
    ``force``: replace a report folder already at ``out_dir`` (never any other folder).
    ``command``: the command line that made the report, for ``provenance.json`` and the page.

    The report is built in a temporary folder beside ``out_dir`` and moved into place once
    complete, under a lock (``.<name>.lock`` beside it): an interruption or a full disk leaves
    ``out_dir`` as it was, and a second process writing the same report is refused in one line.
    """
    if x_axis not in X_AXES:
        raise UserError(f"x axis must be one of {', '.join(X_AXES)}, not {x_axis!r}")
    if returns not in RETURNS:
        raise UserError(f"returns must be one of {', '.join(RETURNS)}, not {returns!r}")
    if hv not in HV_METHODS:
        raise UserError(f"HV normalisation must be one of {', '.join(HV_METHODS)}, not {hv!r}")
    rendering = video_rendering or REPORT_RENDERING
    if videos:
        check_video_writer(rendering.fmt)
        check_opengl()
    out_dir = Path(out_dir)
    if test is not None and test not in TESTS:
        raise UserError(f"test must be one of {', '.join(TESTS)}, not {test!r}")
    with sibling_lock(out_dir, "report"), writing(out_dir):
        remove_leftovers(out_dir)  # of an interrupted report: it may put the old one back
        check_output(out_dir, REPORT_FOLDER, force)  # again: another process may have written it
        with building(out_dir) as partial:
            return _write_report(
                results_dir,
                partial,
                x_axis,
                warn,
                returns,
                hv,
                reference_algorithm,
                rendering if videos else None,
                progress,
                test,
                command,
            )


def _write_report(
    results_dir: str | Path,
    out_dir: Path,
    x_axis: str,
    warn: Warn,
    returns: str,
    hv: str,
    reference_algorithm: str,
    video_rendering: Rendering | None,
    progress: bool,
    test: str | None,
    command: list[str] | None,
) -> dict:
    """:func:`build_report`'s work, written into the (new, empty) folder ``out_dir``."""
    runs, skipped = load_results(results_dir, warn)
    paired, test = choose_test(runs, test)
    held_out_episodes = require_held_out(runs, results_dir) if returns == "held-out" else None
    objective_names: dict[str, list[str]] = {}
    for run in runs:
        objective_names.setdefault(run.env, run.objective_names)
    finals = {(r.env, r.algorithm, r.trial): final_set(r, returns) for r in runs}
    references: dict[str, np.ndarray] = {}
    training_references: dict[str, np.ndarray] = {}
    for env in objective_names:
        env_runs = [r for r in runs if r.env == env]
        try:
            reference = reference_front(finals[(r.env, r.algorithm, r.trial)] for r in env_runs)
            training_references[env] = reference_front(r.final_front for r in env_runs)
            references[env] = reference
        except ValueError:
            training_references.pop(env, None)
            warn(f"leaving out {env}: no finite point in any final set")
    runs = [r for r in runs if r.env in references]
    if not runs:
        raise UserError(f"no run under {results_dir} has a finite final set")

    bounds: dict[str, HVBounds] = {}
    training_bounds: dict[str, HVBounds] = {}
    left_out: dict[str, int] = {}
    training_left_out: dict[str, int] = {}
    if hv == "bounds":
        for env in references:
            env_runs = [r for r in runs if r.env == env]
            bounds[env], left_out[env] = environment_bounds(
                [finals[(r.env, r.algorithm, r.trial)] for r in env_runs],
                [final_episodes(r, returns) for r in env_runs],
            )
            training_bounds[env], training_left_out[env] = environment_bounds(
                [r.final_front for r in env_runs],
                [final_episodes(r, "training") for r in env_runs],
            )

    _write_fronts(out_dir / "reference_fronts", references, objective_names)
    if returns != "training":
        _write_fronts(
            out_dir / "reference_fronts" / "training", training_references, objective_names
        )

    rows = indicator_rows(runs, training_references, training_bounds or None)
    with open(out_dir / "indicators.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env", "algorithm", "trial", "generation", "indicator", "value"])
        writer.writerows([*row[:5], repr(float(row[5]))] for row in rows)
        generation_utility = utility.generation_rows(runs)
        writer.writerows([*row[:5], repr(float(row[5]))] for row in generation_utility)
    finals_rows = final_rows(runs, finals, references, bounds or None)
    utility_rows = utility.final_rows(runs, finals)
    with open(out_dir / "final_indicators.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env", "algorithm", "trial", "indicator", "value", "returns"])
        writer.writerows([*row[:4], repr(float(row[4])), returns] for row in finals_rows)
        writer.writerows([*row[:4], repr(float(row[4])), returns] for row in utility_rows)

    observations = [Observation(*row) for row in finals_rows]
    summary = summarise(observations, reference=reference_algorithm, test=test, paired=paired)
    summary.update(
        returns=returns,
        held_out_episodes=held_out_episodes,
        hv_normalisation={
            "method": hv,
            "reference_point": HV_REFERENCE_POINT if hv == "bounds" else 0.0,
            "bounds": _bounds_info(bounds, left_out),
        },
    )
    curves = evolution_curves(rows, runs, x_axis)
    step_curves = curves if x_axis == "steps" else evolution_curves(rows, runs, "steps")
    efficiency = sample_efficiency(step_curves.get("hv", {}), reference_algorithm)
    _write_efficiency(out_dir, efficiency)
    fractions, costs = budget_fractions([*rows, *generation_utility], runs), run_costs(runs)
    write_budget_tables(out_dir, fractions, costs, display_name)
    (out_dir / "table.md").write_text(table_markdown(summary), encoding="utf-8")
    (out_dir / "ranks.md").write_text(ranks_markdown(summary), encoding="utf-8")
    (out_dir / "table.tex").write_text(table_latex(summary), encoding="utf-8")
    write_table_csv(summary, out_dir / "table.csv")
    summary["utility"] = utility.utility_summary(
        utility_rows, reference_algorithm, summary, objective_names
    )
    utility.write_utility(out_dir, summary["utility"], objective_names)
    figures = draw_figures(
        out_dir, summary, runs, observations, references, objective_names, curves, x_axis, finals
    )
    best = best_trial_fronts(runs, observations, finals)
    by_key = {(r.env, r.algorithm, r.trial): r for r in runs}
    policies = {  # env -> algorithm -> the row of front.csv behind each point of its final set
        env: {a: final_policies(by_key[(env, a, t)], returns) for a, (t, _) in per.items()}
        for env, per in best.items()
    }
    rendered = {}
    if video_rendering:
        rendered = render_videos(
            out_dir, runs, best, policies, objective_names, video_rendering, progress, warn
        )
    write_plotly_js(out_dir)
    interactive = {
        env: front_html(
            safe_name(env),
            f"{env}: best trials, {returns} returns",
            best.get(env, {}),
            policies.get(env, {}),
            references[env],
            objective_names[env],
            rendered.get(env),
            "held-out mean" if returns == "held-out" else "training mean",
        )
        for env in summary["environments"]
    }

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
    summary.update(
        results_dir=str(results_dir),
        n_runs=len(runs),
        trials=trials,
        skipped_runs=[{"path": p, "reason": r} for p, r in skipped],
        reference_fronts=_reference_info(references, objective_names, "reference_fronts"),
        evolution=evolution,
        sample_efficiency=efficiency,
        budget_fractions=fractions,
        run_costs=costs,
        front_figures=FRONT_SOURCE,
        figures=figures,
        videos=rendered,
    )
    summary = json_ready(summary)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    info = provenance(results_dir, runs, command)
    write_provenance(out_dir, info)
    write_index(out_dir, summary, figures, x_axis, interactive, info)
    return summary
