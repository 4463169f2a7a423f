"""Where a study's jobs run: a local process pool (the default) or a Ray cluster.

Both run one job per worker at a time and hand every outcome back to the driver, which alone
writes run folders. A job's result depends only on its :class:`~omopso_rl.runner.RunSpec`, so
a study gives the same results on either executor and with any number of workers.

A job that raises is returned as a :class:`JobFailure` and does not stop the others; a worker
process that dies fails only the jobs it was running. When the driver is interrupted (Ctrl-C,
SIGTERM) the workers are terminated before it exits; a worker whose driver was killed outright
(SIGKILL) notices that its parent is gone and exits too.
"""

from __future__ import annotations

import os
import signal
import threading
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from .errors import UserError

EXECUTORS = ("local", "ray")
# Thread pools of numerical libraries: one thread per job, since jobs already fill the cores.
_SINGLE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass(frozen=True)
class JobFailure:
    """A job that did not return: its error on one line, and the full traceback."""

    error: str
    traceback: str = ""


def call_job(function: Callable[[Any], Any], item: Any) -> Any:
    """``function(item)``, with an exception turned into a :class:`JobFailure`."""
    try:
        return function(item)
    except Exception as error:  # a failing job is reported, never raised in a worker
        message = f"{type(error).__name__}: {error}".splitlines()[0]
        return JobFailure(error=message, traceback=traceback.format_exc())


def _watch_parent(parent: int) -> None:
    """Exit this worker once the process that started it is gone (its driver was killed)."""
    while True:
        threading.Event().wait(1.0)
        if os.getppid() != parent:
            os._exit(1)


def _init_worker(parent: int) -> None:
    # Ctrl-C reaches the whole process group; the driver alone handles it and stops the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _single_thread_environment() -> None:
    for name in _SINGLE_THREAD:
        os.environ.setdefault(name, "1")


class LocalExecutor:
    """A pool of ``workers`` processes (``spawn``: safe with MuJoCo and threads)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = int(workers or os.cpu_count() or 1)
        self._pool = None

    def _start(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        _single_thread_environment()
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(os.getpid(),),
        )
        return self._pool

    def map_unordered(
        self, function: Callable[[Any], Any], items: Iterable[Any], started=None
    ) -> Iterator[tuple[Any, Any]]:
        """Yield ``(item, function(item) or JobFailure)`` as jobs finish, ``workers`` at a time.

        ``started(item)`` is called when a job is handed to a worker.
        """
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        queue = list(items)[::-1]
        running: dict = {}
        pool = self._pool or self._start()
        while queue or running:
            while queue and len(running) < self.workers:
                item = queue.pop()
                running[pool.submit(call_job, function, item)] = item
                if started is not None:
                    started(item)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                item = running.pop(future)
                try:
                    yield item, future.result()
                except BrokenProcessPool:
                    broken = True
                    yield item, JobFailure("a worker process died while running this job")
            if broken:
                # Every job of a broken pool fails; those still running are lost too.
                for future, item in running.items():
                    try:
                        yield item, future.result()
                    except BrokenProcessPool:
                        yield item, JobFailure("a worker process died while running this job")
                running.clear()
                self.close()
                pool = self._start()

    def close(self) -> None:
        """Stop the pool now, terminating jobs still running."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # the standard pool has no public way to stop a running job
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)
            if process.is_alive():
                process.kill()

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _ray():
    try:
        import ray
    except ImportError:
        raise UserError(
            "the ray executor needs Ray: pip install 'omopso-rl[ray]' (or: pip install 'ray[default]')"
        ) from None
    return ray


class RayExecutor:
    """Each job a Ray task on a local instance (``address=None``) or an existing cluster."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        self.ray = _ray()
        self.address = address
        self._started = False
        _single_thread_environment()
        if not self.ray.is_initialized():
            options = {"include_dashboard": False, "log_to_driver": False}
            if address is None:
                options["num_cpus"] = int(workers or os.cpu_count() or 1)
            try:
                self.ray.init(address=address, **options)
            except ConnectionError as error:
                raise UserError(f"cannot reach the Ray cluster at {address}: {error}") from None
            self._started = True
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        self.workers = int(workers or cpus)
        self._task = self.ray.remote(num_cpus=1, max_retries=0)(call_job)
        self._refs: dict = {}

    def map_unordered(
        self, function: Callable[[Any], Any], items: Iterable[Any], started=None
    ) -> Iterator[tuple[Any, Any]]:
        """As :meth:`LocalExecutor.map_unordered`, the jobs being Ray tasks."""
        ray = self.ray
        queue = list(items)[::-1]
        running = self._refs
        while queue or running:
            while queue and len(running) < self.workers:
                item = queue.pop()
                running[self._task.remote(function, item)] = item
                if started is not None:
                    started(item)
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                item = running.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as error:  # the task's worker died, or Ray lost it
                    result = JobFailure(f"{type(error).__name__}: {error}".splitlines()[0])
                yield item, result

    def close(self) -> None:
        """Cancel running tasks and, if this executor started Ray, stop it."""
        for ref in list(self._refs):
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # already finished or gone
                pass
        self._refs.clear()
        if self._started:
            self.ray.shutdown()
            self._started = False

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_executor(name: str, workers: int | None = None, address: str | None = None):
    """The executor ``name`` (``local`` or ``ray``) with ``workers`` parallel jobs."""
    if name == "local":
        if address is not None:
            raise UserError("--address is for the ray executor; add --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, address)
    raise UserError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
