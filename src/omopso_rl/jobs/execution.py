"""Where a folder's jobs run: the ``[execution]`` table of a study or sensitivity file (the
executor, the parallel jobs, a Ray cluster's address), and the parallel jobs that fit here."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from ..core.errors import UserError
from ..core.machine import cap_workers, fitting_workers, format_bytes
from .executors import EXECUTORS, Executor, make_executor


@dataclass(frozen=True)
class Execution:
    """Where and how wide a folder's jobs run (never part of a result): the executor, the
    parallel jobs (None: all cores, or the cluster's) and a Ray cluster's address."""

    executor: str = "local"
    workers: int | None = None
    address: str | None = None

    def workers_for(self, pending: int, job_memory: Callable[[], int]) -> int | None:
        """The parallel jobs: as asked, but on this machine no more than its cores, the
        ``pending`` jobs and the jobs of ``job_memory()`` bytes (the largest) that fit in
        memory; on a cluster its own resources decide."""
        if self.address is not None:
            return self.workers
        return capped_workers(self.workers, pending, job_memory())

    def start(self, pending: int, job_memory: Callable[[], int]) -> Executor:
        """A new executor for ``pending`` jobs (:meth:`workers_for`)."""
        return make_executor(self.executor, self.workers_for(pending, job_memory), self.address)


def check_execution(source: str, execution: dict) -> tuple[str, int | None]:
    """``[execution]``: a known executor, an address only for Ray, at least one worker; the
    executor and the workers (None: all cores)."""
    executor = execution.get("executor", "local")
    if executor not in EXECUTORS:
        raise UserError(f"{source}: unknown executor {executor!r}; choose one of local, ray")
    if executor == "local" and execution.get("address") is not None:
        raise UserError(f'{source}: an address is for the ray executor; set executor = "ray"')
    workers = execution.get("workers")
    if workers is not None and workers < 1:
        raise UserError(f"{source}: execution.workers must be at least 1, got {workers}")
    return executor, workers


def capped_workers(workers: int | None, pending: int, per_job: int) -> int:
    """Parallel jobs on this machine: ``workers`` (None: all cores), but no more than its
    cores, the ``pending`` jobs and the jobs of ``per_job`` bytes that fit in memory (said
    in one line when capped)."""
    workers, note = cap_workers(workers, "workers")
    workers = min(workers, pending)
    fitting = fitting_workers(per_job, workers)
    if fitting < workers:
        note = (
            f"workers: {workers} capped to {fitting}, as many jobs of about "
            f"{format_bytes(per_job)} as fit in memory"
        )
        workers = fitting
    if note:
        print(f"omopso-rl: note: {note}", file=sys.stderr)
    return workers
