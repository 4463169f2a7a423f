"""The job service: a folder of jobs, each one whole run, resumable, checked, never mixed.

Any command that runs many runs as jobs (``study``, ``sensitivity``) hands this module its
folder ``<out>``, what kind of folder it is (a :class:`FolderKind`) and, once the folder is
locked, a :class:`JobSet` (its jobs, the run of each, where they run); :func:`run_folder` does
the rest and returns one :class:`JobsResult`. The folder holds

- an identity file (e.g. ``study.json``, :mod:`~omopso_rl.jobs.identity`): the settings that
  decide every result, as a dict, with the source file's path and SHA-256 beside it; a folder
  started with another identity is refused, never mixed;
- ``runs/.../``: one run folder per finished job (docs/run-folder.md), written as the job ends;
- ``budgets.csv``: evaluations, episodes and environment steps of every finished run;
- ``failures.json``: the jobs that failed in the last invocation, with their errors;
- ``.lock``: while a process works on the folder, its PID, host and start time.

One process at a time: :class:`~omopso_rl.jobs.locks.FolderLock` takes ``.lock`` with ``flock``
(atomic, and released by the kernel when its process ends, however it ends), so a second
process is refused with one line naming the first, and a lock left by a process that is gone
is simply taken over (said in one line).

A job is any object with a ``label`` (for messages), a ``seed`` and a ``folder(out)``; it is a
dataclass, so that ``failures.json`` can list its fields. Its run is a
:class:`~omopso_rl.run.runner.RunSpec`. Of the run layer this module uses only its public entry
points: run a spec (:func:`~omopso_rl.run.runner.run`), write, load and tell a half-written run
folder (:mod:`~omopso_rl.run.folder`), write files atomically (:mod:`~omopso_rl.run.outputs`).
Starting the same jobs again runs only those without a run folder.
"""

from __future__ import annotations

import shutil
import sys
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, Protocol, TypeVar

from ..core.errors import UserError
from ..run.folder import RunRecord, is_partial, load_run, write_run
from ..run.outputs import OutputKind, check_output, writing
from ..run.runner import RunSpec, draw_front
from ..run.runner import run as run_spec
from .budgets import budget_rows, write_budgets
from .execution import Execution
from .executors import JobFailure, report_progress
from .identity import (
    FORMAT_VERSION,
    UnknownFormat,
    amend_identity,
    differences,
    open_folder,
    source_identity,
    stored_identity,
    write_json,
)
from .locks import LOCK_FILE, FolderLock
from .progress import JobsProgress
from .reuse import reuse_runs

__all__ = [  # its own names, and those of .identity and .locks that callers read here
    "FAILURES_FILE",
    "FORMAT_VERSION",
    "LOCK_FILE",
    "FolderKind",
    "FolderLock",
    "Job",
    "JobSet",
    "JobsResult",
    "UnknownFormat",
    "amend_identity",
    "check_finished",
    "differences",
    "execute",
    "finished",
    "open_folder",
    "pending_jobs",
    "remove_partial_runs",
    "run_folder",
    "run_jobs",
    "source_identity",
    "stored_identity",
    "write_failures",
    "write_json",
]

FAILURES_FILE = "failures.json"


class Job(Protocol):
    """What this module needs of a job (a dataclass: ``failures.json`` lists its fields)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def label(self) -> str: ...

    @property
    def seed(self) -> int: ...

    def folder(self, out: Path) -> Path: ...


JobT = TypeVar("JobT", bound=Job)  # one kind of job (a study's, a sensitivity analysis's)


# --------------------------------------------------------------------------------------------
# The folder's runs (its identity file: .identity)


def remove_partial_runs(out: Path) -> list[Path]:
    """Delete the leftovers of runs cut off while being written; return what was removed."""
    runs = Path(out) / "runs"
    if not runs.is_dir():
        return []
    leftovers = sorted(
        p
        for p in runs.rglob(".*")
        if p.is_dir() and (is_partial(p) or p.name.endswith(".replaced"))
    )
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True)
    return leftovers


def finished(job: Job, out: Path) -> bool:
    """Whether ``job`` has its run folder (complete by construction: folders are written whole)."""
    return (job.folder(out) / "config.json").is_file()


def check_finished(job: Job, spec: RunSpec, out: Path) -> None:
    """Raise a UserError if the run folder of ``job`` is unreadable or holds another run."""
    record = load_run(job.folder(out))
    config = record.config
    if (config.get("env_id"), config.get("algorithm"), config.get("trial"), config.get("seed")) != (
        spec.env_id,
        spec.algorithm,
        spec.trial,
        spec.seed,
    ):
        raise UserError(f"{job.folder(out)} does not hold the run of {job.label}")


def pending_jobs(jobs: Iterable[JobT], spec: Callable[[JobT], RunSpec], out: Path) -> list[JobT]:
    """The jobs without a run folder; the run folders of the others are checked."""
    pending: list[JobT] = []
    for job in jobs:
        if finished(job, out):
            check_finished(job, spec(job), out)
        else:
            pending.append(job)
    return pending


# --------------------------------------------------------------------------------------------
# Failures


def write_failures(failures: Iterable[tuple[Job, JobFailure]], out: Path) -> None:
    """Write ``out/failures.json`` (the job's fields, error, traceback), or remove it if none."""
    path = Path(out) / FAILURES_FILE
    failures = list(failures)
    if not failures:
        path.unlink(missing_ok=True)
        return
    write_json(
        path,
        [
            {**asdict(job), "error": failure.error, "traceback": failure.traceback}
            for job, failure in failures
        ],
    )


# --------------------------------------------------------------------------------------------
# Running


def execute(item: tuple[Job, RunSpec]) -> RunRecord:
    """Run one ``(job, spec)`` (in a worker): its :class:`~omopso_rl.run.folder.RunRecord`.

    Each generation's history row goes to the driver as the job's progress.
    """
    return run_spec(item[1], progress=report_progress)


def _write_outcome(
    job: JobT, record: RunRecord, out: Path, annotate: Callable[[JobT, RunRecord], None] | None
) -> JobFailure | None:
    """Annotate and write the run folder of ``job``. An error of this record (a value strict
    JSON cannot hold) is the job's failure, never the driver's; a folder that cannot be written
    at all (a UserError: disk full, no permission) stops everything."""
    try:
        if annotate is not None:
            annotate(job, record)
        write_run(job.folder(out), record, figure=draw_front)
    except UserError:
        raise
    except Exception as error:
        message = f"{type(error).__name__}: {error}".splitlines()[0]
        return JobFailure(f"its run folder cannot be written: {message}", traceback.format_exc())
    return None


@dataclass
class JobsResult:
    """What one invocation did: its jobs, those done before, those done now (run, or copied
    from another folder: ``reused``), those that failed; the budgets of every finished run,
    and what the command made of the runs once all were done (a sensitivity analysis's
    ``summary.json``; None otherwise)."""

    total: int
    already_done: int
    completed: list
    failures: list[tuple[Any, JobFailure]]
    budgets: list[dict] = field(default_factory=list)
    summary: dict | None = None
    reused: list = field(default_factory=list)  # of ``completed``: copied from another folder

    @property
    def ok(self) -> bool:
        return not self.failures


def run_jobs(
    jobs: Sequence[JobT],
    spec: Callable[[JobT], RunSpec],
    out: Path,
    make_executor: Callable[[int], Any],
    *,
    marker: str,
    executor=None,
    function: Callable[[tuple[JobT, RunSpec]], RunRecord] = execute,
    annotate: Callable[[JobT, RunRecord], None] | None = None,
    quiet: bool = False,
    desc: str = "study",
    progress: JobsProgress | None = None,
    reuse: Sequence[Path] = (),
) -> JobsResult:
    """Run every job of ``jobs`` that has no run folder in ``out`` yet; write each as it ends.
    A job whose run one of the folders ``reuse`` already holds has it copied instead
    (:func:`omopso_rl.jobs.reuse.reuse_runs`).

    The caller holds the folder's :class:`FolderLock` and has opened it (``marker`` is its
    identity file). The jobs run on ``executor`` if given, else on ``make_executor(number of
    pending jobs)``, closed at the end. ``annotate(job, record)`` may add to a record before it
    is written. A run folder that cannot be written (disk full, folder removed) stops
    everything with a one-line UserError; the runs written before stay, and the same command
    resumes once the cause is fixed.
    """
    out = Path(out)
    with writing(out):
        remove_partial_runs(out)
    pending = pending_jobs(jobs, spec, out)
    already_done = len(jobs) - len(pending)
    failures: list[tuple[JobT, JobFailure]] = []
    reused: list[JobT] = []
    if reuse and pending:
        with writing(out):
            reused = reuse_runs(pending, spec, out, reuse, annotate)
        if reused and not quiet:
            print(f"{desc}: {len(reused)} runs copied from {', '.join(map(str, reuse))}")
        pending = [job for job in pending if job not in reused]
    completed: list[JobT] = list(reused)
    if pending:
        own = executor is None
        if own:
            executor = make_executor(len(pending))
        if progress is None:
            progress = JobsProgress(
                len(jobs), already_done + len(reused), quiet=quiet, desc=desc, pending=pending
            )
        specs = {job: spec(job) for job in pending}
        try:
            items = [(job, specs[job]) for job in pending]
            outcomes = executor.map_unordered(
                function,
                items,
                started=lambda item: progress.started(item[0], item[1].generations + 1),
                progress=lambda item, row: progress.job_progress(item[0], row),
                lost=lambda item, losses: progress.lost(item[0], losses),
            )
            for (job, _), outcome in outcomes:
                if isinstance(outcome, JobFailure):
                    failures.append((job, outcome))
                    progress.finished(job, outcome)
                    write_failures(failures, out)
                    continue
                if not (out / marker).is_file():
                    raise UserError(
                        f"{out / marker} is gone: the folder was removed or replaced while "
                        "this process ran; stopping without writing more into it"
                    )
                failure = _write_outcome(job, outcome, out, annotate)
                if failure is not None:
                    failures.append((job, failure))
                    progress.finished(job, failure)
                    write_failures(failures, out)
                    continue
                completed.append(job)
                progress.finished(job, None)
                for warning in outcome.config.get("warnings", []):
                    progress.note(f"warning: {job.label}: {warning}")
        finally:
            progress.close()
            if own:
                executor.close()
    write_failures(failures, out)
    return JobsResult(len(jobs), already_done, completed, failures, reused=reused)


# --------------------------------------------------------------------------------------------
# The driver: what a command hands the job service


@dataclass(frozen=True)
class FolderKind:
    """A kind of job folder (a study's, a sensitivity analysis's): its identity file, what
    messages call it, what ``check_output`` knows it as, its tag (the progress bar's label and
    the key of each run's ``config.json`` that says which job the run was) and the columns of
    its ``budgets.csv`` (``budget_key(job)`` gives a job's)."""

    marker: str
    noun: str
    output: OutputKind
    tag: str
    budget_columns: tuple[str, ...]
    budget_key: Callable[[Any], dict]


@dataclass
class JobSet(Generic[JobT]):
    """What a command hands the job service once its folder is open: the jobs, the run of
    each, where they run and the memory of the largest (to cap local workers); ``entry(job)``,
    written into the run's ``config.json`` under the folder's tag; the jobs in the order of
    ``budgets.csv`` (default: ``jobs``'s); ``finish()``, called under the lock once every job
    has its run folder, makes the result's ``summary``."""

    jobs: Sequence[JobT]
    spec: Callable[[JobT], RunSpec]
    execution: Execution
    job_memory: Callable[[], int]
    entry: Callable[[JobT], dict]
    budget_order: Sequence[JobT] | None = None
    finish: Callable[[], dict] | None = None


def run_folder(
    out: str | Path,
    kind: FolderKind,
    open_jobs: Callable[[Path], JobSet],
    *,
    quiet: bool = False,
    executor=None,
    progress: JobsProgress | None = None,
    reuse: Sequence[Path] = (),
) -> JobsResult:
    """Run every job without a run folder in ``out`` yet (or copy its run from one of the
    folders ``reuse``, where one holds it); write each as it ends.

    ``out`` is checked (``kind.output``) and locked (:class:`FolderLock`; a lock taken over
    from a process that is gone is said in one line unless ``quiet``); ``open_jobs(out)``
    then opens the folder (creates it, or checks its identity) and returns its
    :class:`JobSet`. The jobs run on ``executor`` if given, else on the set's execution;
    ``budgets.csv`` is written last.
    """
    out = check_output(out, kind.output)
    with FolderLock(out, kind=kind.noun) as lock:
        if lock.previous and not quiet:
            print(
                f"omopso-rl: note: took over the lock of PID {lock.previous.get('pid')} on "
                f"{lock.previous.get('host')}, which is gone",
                file=sys.stderr,
            )
        found = open_jobs(out)

        def annotate(job, record: RunRecord) -> None:
            record.config[kind.tag] = found.entry(job)

        result = run_jobs(
            found.jobs,
            found.spec,
            out,
            lambda pending: found.execution.start(pending, found.job_memory),
            marker=kind.marker,
            executor=executor,
            annotate=annotate,
            quiet=quiet,
            desc=kind.tag,
            progress=progress,
            reuse=reuse,
        )
        order = found.jobs if found.budget_order is None else found.budget_order
        result.budgets = budget_rows(order, out, kind.budget_key)
        write_budgets(result.budgets, out, kind.budget_columns)
        if found.finish is not None and result.already_done + len(result.completed) == result.total:
            result.summary = found.finish()
    return result
