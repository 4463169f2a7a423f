"""Runs that another job folder already holds, copied instead of run again.

A job's run is decided by its :class:`~omopso_rl.run.runner.RunSpec` alone (its seed included), so
where another folder of the same layout (another study's) holds a finished run of the same
job with the same settings and package versions, copying it gives what running it would give
(docs/study.md, "Runs another study already made"). The job service
(:func:`omopso_rl.jobs.service.run_jobs`) calls :func:`reuse_runs` before it runs anything.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol, TypeVar

from ..core.errors import UserError
from ..core.versions import installed_versions
from ..run.config import RunConfig
from ..run.folder import RunRecord, copy_run, load_run
from ..run.runner import RunSpec, package_versions


class Job(Protocol):
    """What this module needs of a job: its run folder under a job folder."""

    def folder(self, out: Path) -> Path: ...


JobT = TypeVar("JobT", bound=Job)


def reusable(job: Job, spec: RunSpec, source: Path) -> RunRecord | None:
    """The finished run of ``job`` in the job folder ``source``, if it is the run that ``spec``
    makes: the same settings (:meth:`~omopso_rl.run.config.RunConfig.defines`) and package
    versions. None if ``source`` has none, or another run, or a folder that does not load."""
    if not (job.folder(source) / "config.json").is_file():
        return None
    try:
        record = load_run(job.folder(source))
        same = RunConfig.of(record.config).defines(spec)
    except (UserError, ValueError, OSError):
        return None
    recorded = record.config.get("versions")
    if not same or not isinstance(recorded, dict):
        return None
    # the study's packages, and those the run's algorithm recorded besides (PGMORL: torch and
    # morl-baselines), each at the version installed now
    expected = package_versions()
    extra = [name for name in recorded if name not in expected]
    if recorded != {**expected, **installed_versions(extra)}:
        return None
    return record


def reuse_runs(
    pending: Sequence[JobT],
    spec: Callable[[JobT], RunSpec],
    out: Path,
    sources: Sequence[Path],
    annotate: Callable[[JobT, RunRecord], None] | None,
) -> list[JobT]:
    """Copy into ``out`` the run of every pending job that one of ``sources`` (other job
    folders, in order) already holds (:func:`reusable`), with this folder's entry in its
    config.json; the jobs whose runs were copied, in ``pending``'s order."""
    reused: list[JobT] = []
    for job in pending:
        for source in sources:
            record = reusable(job, spec(job), Path(source))
            if record is not None:
                if annotate is not None:
                    annotate(job, record)
                copy_run(job.folder(Path(source)), job.folder(out), record.config)
                reused.append(job)
                break
    return reused
