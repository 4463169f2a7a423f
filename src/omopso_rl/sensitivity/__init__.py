"""Global sensitivity analysis of an algorithm's hyper-parameters, with SALib (docs/sensitivity.md).

``omopso-rl sensitivity FILE.toml --out DIR``: the file (:mod:`.settings`) names algorithms,
problems (MO-Gymnasium ids and pymoo test problems by name), run budgets, parameters with their
ranges, the method (Morris screening, or Sobol' indices) and its size, and the replicates. Every
design point × replicate × problem × algorithm is one whole run, a job of
:mod:`omopso_rl.jobs`: resumable after a kill with identical results, on the local pool or on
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

from dataclasses import dataclass
from pathlib import Path

from .. import jobs
from ..executors import JobFailure, make_executor
from .settings import Job, Parameter, Sensitivity, build, load, parse

MARKER = "sensitivity.json"
BUDGET_COLUMNS = ("problem", "algorithm", "point", "replicate", *jobs.BUDGET_FIELDS)

__all__ = [
    "Job",
    "Parameter",
    "Sensitivity",
    "SensitivityResult",
    "build",
    "load",
    "parse",
    "run_sensitivity",
]


@dataclass
class SensitivityResult:
    """What one invocation did, and the analysis if every run is done."""

    total: int
    already_done: int
    completed: list[Job]
    failures: list[tuple[Job, JobFailure]]
    summary: dict | None  # summary.json's content; None while runs are missing

    @property
    def ok(self) -> bool:
        return not self.failures


def open_folder(sensitivity: Sensitivity, out: Path, source: str | None = None) -> None:
    """Create ``out`` for ``sensitivity``, or check that it was started with the same settings."""
    import hashlib

    extra = None
    if jobs.stored_identity(out, MARKER) is None:
        text = Path(source).read_bytes() if source and Path(source).is_file() else b""
        extra = {
            "source": source,
            "source_sha256": hashlib.sha256(text).hexdigest() if text else None,
        }
    jobs.open_folder(out, sensitivity.identity(), MARKER, kind="sensitivity analysis", extra=extra)


def _budget_key(job: Job) -> dict:
    return {
        "problem": job.problem,
        "algorithm": job.algorithm,
        "point": job.point,
        "replicate": job.replicate,
    }


def run_sensitivity(
    sensitivity: Sensitivity,
    out: str | Path,
    *,
    source: str | None = None,
    quiet: bool = False,
    executor=None,
) -> SensitivityResult:
    """Run every job without a run folder in ``out``; analyse once every run is done.

    One process at a time: the folder is locked while this runs (:class:`jobs.FolderLock`).
    """
    import sys

    from ..outputs import SENSITIVITY_FOLDER, check_output
    from ..resources import spec_memory
    from .page import write_outputs

    out = check_output(out, SENSITIVITY_FOLDER)
    all_jobs = sensitivity.jobs()

    def new_executor(pending: int):
        workers = sensitivity.workers
        if sensitivity.address is None:
            largest = max(spec_memory(sensitivity.spec(job)).total for job in all_jobs)
            workers = jobs.capped_workers(workers, pending, largest)
        return make_executor(sensitivity.executor, workers, sensitivity.address)

    def annotate(job: Job, record) -> None:
        assert sensitivity.design is not None  # the jobs exist: the design is drawn
        row = sensitivity.design[job.point]
        record.config["sensitivity"] = {
            "name": sensitivity.name,
            "seed": sensitivity.seed,
            "job_seed": job.seed,
            "point": job.point,
            "replicate": job.replicate,
            "parameters": {
                p.name: p.value(x) for p, x in zip(sensitivity.parameters, row, strict=True)
            },
        }

    with jobs.FolderLock(out, kind="sensitivity analysis") as lock:
        if lock.previous and not quiet:
            print(
                f"omopso-rl: note: took over the lock of PID {lock.previous.get('pid')} on "
                f"{lock.previous.get('host')}, which is gone",
                file=sys.stderr,
            )
        open_folder(sensitivity, out, source)
        result = jobs.run_jobs(
            all_jobs,
            sensitivity.spec,
            out,
            new_executor,
            marker=MARKER,
            executor=executor,
            annotate=annotate,
            quiet=quiet,
            desc="sensitivity",
        )
        jobs.write_budgets(jobs.budgets(all_jobs, out, _budget_key), out, BUDGET_COLUMNS)
        summary = None
        if result.already_done + len(result.completed) == result.total:
            summary = write_outputs(sensitivity, out, source=source)
    return SensitivityResult(
        result.total, result.already_done, result.completed, result.failures, summary
    )
