"""The functions behind the package's public names (:mod:`omopso_rl`): train, study, report, HV.

Signs: a run folder, :func:`train`'s record, :func:`omopso_rl.load_run` and
:func:`omopso_rl.evaluate_policies` all give returns in reward units (higher is better). Only
pymoo's own results (``res.F`` of ``pymoo.optimize.minimize`` on
:func:`omopso_rl.make_problem`) hold negated returns, since pymoo minimises.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import moocore
import numpy as np

from .core.errors import UserError
from .jobs.service import JobsResult
from .report import build_report
from .report.compare import compare_setups as compare_studies
from .report.compare import load_setups, write_comparison
from .run.folder import RunRecord, write_run
from .run.folder_files import LiveHistory
from .run.runner import RunSpec, draw_front
from .run.runner import run as run_spec
from .study import SCHEMA, load_study
from .study import run_study as run_study_jobs

Callback = Callable[[dict], None]


def train(
    env_id: str = "mo-swimmer-v5",
    *,
    algorithm: str = "omopso",
    out: str | Path | None = None,
    force: bool = False,
    on_generation: Callback | None = None,
    history: str | Path | None = None,
    options: dict[str, Any] | None = None,
    **settings: Any,
) -> RunRecord:
    """Run ``algorithm`` on ``env_id`` and return its record; with ``out``, also write the run
    folder there (``force``: replace a run folder that is there).

    ``settings`` are run settings by name (``pop_size=8``, ``generations=3``, ``episodes=1``,
    ``max_episode_steps=50``, ``seed=0``, ...: :class:`omopso_rl.RunSpec` lists them, with the
    paper's values as defaults); ``options`` the algorithm's options (``{"epsilon": 0.01}``).
    ``on_generation(row)`` is called at the end of every generation with its history row
    (``generation``, ``evaluations``, ``episodes``, ``steps``, ``diverged``, ``wall_time_s``,
    ``front_size``); ``history`` names a file that gets the run's history.csv as it goes,
    one row appended and flushed per generation (its final bytes are the run folder's).

    >>> record = train("mo-swimmer-v5", pop_size=4, generations=1, episodes=1,
    ...                max_episode_steps=20, held_out_episodes=1)  # doctest: +SKIP
    >>> record.front.shape  # doctest: +SKIP
    (3, 2)
    """
    spec = RunSpec(env_id, algorithm=algorithm, algorithm_options=dict(options or {}), **settings)
    spec.check_settings()
    live = None if history is None else LiveHistory(history)

    def progress(row: dict) -> None:
        if live is not None:
            live(row)
        if on_generation is not None:
            on_generation(dict(row))

    try:
        record = run_spec(spec, progress=progress)
    finally:
        if live is not None:
            live.close()
    if out is not None:
        write_run(out, record, force=force, figure=draw_front)
    return record


def run_study(
    path: str | Path,
    out: str | Path,
    *,
    quiet: bool = True,
    shard: tuple[int, int] | None = None,
    **overrides: Any,
) -> JobsResult:
    """Run the study file ``path`` into the study folder ``out`` (resuming it: runs already
    there are kept) and return its result (counts, completed runs, failures).

    ``overrides`` replace the file's settings by name, as the ``study`` command's options do
    (``generations=2``, ``trials=1``, ``environments=["mo-swimmer-v5"]``, ...). ``shard = (i,
    n)`` runs only shard ``i`` of ``n`` (docs/study.md, "A cluster without Ray").
    """
    known = {key for table in SCHEMA.values() for key in table}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise UserError(
            f"unknown study setting {unknown[0]!r}; choose one of {', '.join(sorted(known))}"
        )
    loaded = load_study(path, {k: v for k, v in overrides.items() if v is not None})
    return run_study_jobs(loaded, out, source=str(path), quiet=quiet, shard=shard)


def write_report(study_folder: str | Path, out: str | Path, **options: Any) -> dict:
    """Write the report of the study folder ``study_folder`` into ``out`` (index.html, tables,
    figures: docs/report.md) and return its numbers; ``options`` are those of the ``report``
    command (``returns="training"``, ``hv="reference"``, ``test="wilcoxon"``, ...)."""
    options.setdefault("progress", False)
    return build_report(study_folder, out, **options)


def compare_setups(
    study_folders: list[str | Path],
    out: str | Path | None = None,
    labels: list[str] | None = None,
    protocol: str = "paper",
) -> dict:
    """Set the runs of studies of one budget that differ in their policy set-up side by side
    (``omopso-rl compare``, docs/report.md): every held-out HV on one normalisation per
    environment, absolute HV, EUM, policies and episode length, each set-up tested against the
    first. Returns the numbers; with ``out``, also writes comparison.csv, .json and .md there."""
    comparison = compare_studies(load_setups([Path(f) for f in study_folders], labels), protocol)
    if out is not None:
        write_comparison(comparison, Path(out))
    return comparison


def hypervolume_at(points, reference_point) -> float:
    """The hypervolume of ``points`` (rows of returns, higher is better, in reward units)
    dominating ``reference_point``, in reward units (no normalisation); points that do not
    dominate the reference point add nothing."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    reference = np.asarray(reference_point, dtype=np.float64).ravel()
    if points.size == 0:
        return 0.0
    if points.shape[1] != len(reference):
        raise UserError(
            f"the points have {points.shape[1]} objectives, the reference point {len(reference)}"
        )
    return float(moocore.hypervolume(points, ref=reference, maximise=True))
