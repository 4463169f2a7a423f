"""Global sensitivity analysis of an algorithm's hyper-parameters, with SALib (docs/sensitivity.md).

``omopso-rl sensitivity FILE.toml --out DIR``: the file (:mod:`.settings`) names algorithms,
problems (MO-Gymnasium ids and pymoo test problems by name), run budgets, parameters with their
ranges, the method (Morris screening, or Sobol' indices) and its size, and the replicates. Every
design point × replicate × problem × algorithm is one whole run, a job of
:mod:`omopso_rl.jobs.service`: resumable after a kill with identical results, on the local pool or on
Ray with identical results, with progress, in a folder that refuses other settings.

The folder ``DIR`` holds ``sensitivity.json`` (its identity: every setting and the design's
hash), ``runs/<problem>/<algorithm>/point_<pppp>/replicate_<rr>/`` (one run folder per job),
``budgets.csv`` and ``failures.json`` as a study's, and, once every run is done, the analysis
(:mod:`.analysis`, :mod:`.page`): ``design.csv``, ``responses.csv``, ``sensitivity.csv``,
``figures/``, ``summary.json`` and ``index.html``.

Job ``(algorithm, problem, point, replicate)`` runs with seed ``derive_seed(seed, algorithm,
problem, point, replicate)``; the design is drawn with ``derive_seed(seed, "design")``.
"""

from __future__ import annotations

from pathlib import Path

from ..core.memory import spec_memory
from ..jobs import service as jobs
from ..jobs.budgets import BUDGET_FIELDS
from ..jobs.execution import Execution
from ..jobs.progress import JobsProgress
from ..run.outputs import SENSITIVITY_FOLDER
from .file import Job, Parameter, Sensitivity, build, load, parse
from .page import write_outputs

MARKER = "sensitivity.json"
BUDGET_COLUMNS = ("problem", "algorithm", "point", "replicate", *BUDGET_FIELDS)

__all__ = [
    "Job",
    "Parameter",
    "Sensitivity",
    "build",
    "load",
    "parse",
    "run_sensitivity",
]


def _budget_key(job: Job) -> dict:
    return {
        "problem": job.problem,
        "algorithm": job.algorithm,
        "point": job.point,
        "replicate": job.replicate,
    }


# A sensitivity analysis's folder, for the job service (omopso_rl.jobs.service).
FOLDER = jobs.FolderKind(
    MARKER, "sensitivity analysis", SENSITIVITY_FOLDER, "sensitivity", BUDGET_COLUMNS, _budget_key
)


def job_entry(sensitivity: Sensitivity, job: Job) -> dict:
    """What each run's ``config.json`` says of its analysis (under ``"sensitivity"``)."""
    assert sensitivity.design is not None  # the jobs exist: the design is drawn
    row = sensitivity.design[job.point]
    return {
        "name": sensitivity.name,
        "seed": sensitivity.seed,
        "job_seed": job.seed,
        "point": job.point,
        "replicate": job.replicate,
        "parameters": {
            p.name: p.value(x) for p, x in zip(sensitivity.parameters, row, strict=True)
        },
    }


def run_sensitivity(
    sensitivity: Sensitivity,
    out: str | Path,
    *,
    source: str | None = None,
    quiet: bool = False,
    executor=None,
    progress: JobsProgress | None = None,
) -> jobs.JobsResult:
    """Run every job without a run folder in ``out``; analyse once every run is done (the
    result's ``summary``). One process at a time: :func:`omopso_rl.jobs.service.run_folder`."""
    all_jobs = sensitivity.jobs()

    def open_jobs(folder: Path) -> jobs.JobSet:
        jobs.open_folder(folder, sensitivity.identity(), MARKER, kind=FOLDER.noun, source=source)
        return jobs.JobSet(
            all_jobs,
            sensitivity.spec,
            Execution(sensitivity.executor, sensitivity.workers, sensitivity.address),
            lambda: max(spec_memory(sensitivity.spec(job)).total for job in all_jobs),
            lambda job: job_entry(sensitivity, job),
            finish=lambda: write_outputs(sensitivity, folder, source=source),
        )

    return jobs.run_folder(
        out, FOLDER, open_jobs, quiet=quiet, executor=executor, progress=progress
    )
