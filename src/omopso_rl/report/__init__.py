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
  of Table 1, on the same returns (:mod:`omopso_rl.report.utility_table`); their rows also join
  ``indicators.csv`` and ``final_indicators.csv``;
- ``protocol.csv``: the protocol (per environment and algorithm: objectives, horizon, γ,
  reference point, episodes, held-out episodes, budget in evaluations and steps); the absolute
  HV at that reference point joins ``final_indicators.csv`` and Table 2 (``hv_abs``);
- ``table.md``, ``table.tex``, ``table.csv``: Table 1 (final sets, mean ± std, best and
  second marks, rank-sum arrows of the reference algorithm against each other one);
- ``sample_efficiency.csv``, ``sample_efficiency.md``: the environment steps each algorithm needs
  to reach the reference algorithm's final mean HV (training returns, per generation), as a
  fraction of the reference algorithm's steps;
- ``budget_fractions.csv``, ``budget_fractions.md``: HV (and EUM) of each algorithm at 10 %,
  25 %, 50 % and 100 % of the environment's step budget; ``run_costs.csv``, ``run_costs.md``:
  wall time per run and steps per second; ``pgmorl_rounds.csv``, ``pgmorl_rounds.md`` (a study
  with PGMORL): every algorithm's HV and EUM at the steps of PGMORL's evaluation rounds
  (:mod:`omopso_rl.report.budget`);
- ``figures/``: fronts per environment (Fig. 1), indicator evolution (Fig. 2), CD diagrams
  (Fig. 3), each as PNG and SVG;
- ``summary.json``: every number above; ``index.html``: one page showing it all, with an
  interactive front per environment (plotly, its JavaScript in ``plotly.min.js``);
- with ``videos=True``, ``videos/<env>/<algorithm>_trial<t>/``: videos of the extremes and the
  knee of each algorithm's best trial (:mod:`omopso_rl.run.render`), played from the page.

A corrupt run folder is skipped with a warning (and listed in summary.json and index.html);
nothing under ``results_dir`` is changed.

The work is done in three steps, data flowing one way: load the runs
(:func:`~omopso_rl.report.loading.load_study`), compute every number from them
(:func:`~omopso_rl.report.compute.compute`) and write the folder from the numbers
(:func:`~omopso_rl.report.files.write_files`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.indicators import check_reference_point
from ..analysis.reference_points import known_environment
from ..analysis.summary import TESTS
from ..core.errors import UserError
from ..core.opengl import check_opengl
from ..jobs.locks import sibling_lock
from ..run.outputs import REPORT_FOLDER, building, check_output, remove_leftovers, writing
from ..run.render import Rendering, check_video_writer
from .compute import ReportNumbers, best_trial_fronts, compute
from .files import write_files
from .index_page import write_index
from .indicator_values import (
    HV_METHODS,
    RETURNS,
    evolution_curves,
    final_observations,
    final_rows,
    indicator_rows,
)
from .loading import RunResult, StudyRuns, Warn, load_results, load_study, warn_stderr
from .protocols import DEFAULT_PROTOCOL, PROTOCOLS, protocol_of
from .provenance import provenance
from .tables import (
    efficiency_markdown,
    format_number,
    table_latex,
    table_markdown,
    table_rows,
    write_table_csv,
)
from .videos import REPORT_RENDERING

__all__ = [
    "PROTOCOLS",
    "ReportNumbers",
    "RunResult",
    "StudyRuns",
    "best_trial_fronts",
    "build_report",
    "compute",
    "efficiency_markdown",
    "evolution_curves",
    "final_observations",
    "final_rows",
    "format_number",
    "indicator_rows",
    "load_results",
    "load_study",
    "table_latex",
    "table_markdown",
    "table_rows",
    "write_files",
    "write_index",
    "write_table_csv",
]

X_AXES = ("generation", "evaluations", "steps")


def check_ref_points(ref_points: dict) -> dict[str, np.ndarray]:
    """``ref_points`` (env -> values) checked: a known environment id, one finite vector each;
    a one-line UserError otherwise."""
    checked = {}
    for env, values in ref_points.items():
        if not known_environment(env):
            raise UserError(f"--ref-point: unknown environment id {env!r}")
        try:
            checked[env] = check_reference_point(values)
        except (TypeError, ValueError) as error:
            raise UserError(f"--ref-point {env}: {error}") from None
    return checked


def build_report(
    results_dir: str | Path,
    out_dir: str | Path,
    x_axis: str = "generation",
    warn: Warn = warn_stderr,
    returns: str = "held-out",
    hv: str = "bounds",
    reference_algorithm: str | None = None,
    videos: bool = False,
    video_rendering: Rendering | None = None,
    progress: bool = True,
    test: str | None = None,
    force: bool = True,
    command: list[str] | None = None,
    trials: int | None = None,
    protocol: str = DEFAULT_PROTOCOL,
    ref_points: dict | None = None,
) -> dict:
    """Write the whole report of the runs under ``results_dir`` into ``out_dir``; return summary.

    ``returns``: ``"held-out"`` (each run's final set re-evaluated on held-out episodes; every
    run must have them) or ``"training"``. ``hv``: ``"bounds"`` (normalised with the bounds of
    every final set of the environment, reference point 1.1) or ``"reference-front"``.
    ``reference_algorithm``: the algorithm whose tests against the others give Table 1's arrows
    (one of the study's; None: :func:`~omopso_rl.statistics.choose_reference`'s rule);
    ``test``: ``"rank-sum"`` or ``"signed-rank"`` (paired by trial, only for a paired study);
    None: the signed-rank test for a paired study, the rank-sum test otherwise.
    ``videos``: also render the extremes and the knee of each algorithm's best trial (with
    ``video_rendering``, default :data:`REPORT_RENDERING`); without OpenGL this fails at once,
    in one line, before anything is written, as it does without imageio-ffmpeg.
    ``force``: replace a report folder already at ``out_dir`` (never any other folder).
    ``command``: the command line that made the report, for ``provenance.json`` and the page.
    ``trials``: only the runs of trials ``0 .. trials-1`` (an interim report of a study that
    is still running: it runs trial by trial, so its first trials are whole).
    ``protocol``: ``"paper"`` (the default), ``"morl-baselines"`` or ``"pgmorl"``
    (:mod:`omopso_rl.report.protocols`): which held-out returns (undiscounted, or discounted
    with γ = 0.99) and which reference points of ``data/reference_points.csv`` the numbers use;
    ``ref_points``: env -> a reference point (reward units) that replaces the declared one.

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
    chosen = protocol_of(protocol)
    if chosen.discounted and returns == "training":
        raise UserError(
            f"--protocol {protocol} reports discounted held-out returns; training returns are "
            "undiscounted: leave out --returns training"
        )
    points = check_ref_points(ref_points or {})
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
            gamma = chosen.gamma if returns == "held-out" else 1.0
            study = load_study(results_dir, returns, test, warn, trials, gamma)
            numbers = compute(study, x_axis, returns, hv, reference_algorithm, warn, chosen, points)
            info = provenance(results_dir, numbers.runs, command)
            return write_files(
                partial, numbers, info, rendering if videos else None, progress, warn
            )
