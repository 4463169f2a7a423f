"""Where a study's jobs run: a local process pool (the default) or a Ray cluster.

Both run one job per worker at a time and hand every outcome back to the driver, which alone
writes run folders. A job's result depends only on its :class:`~omopso_rl.run.runner.RunSpec`, so
a study gives the same results on either executor and with any number of workers.

A job that raises is returned as a :class:`JobFailure`, is not retried, and does not stop the
others. A worker process that dies (the kernel's OOM killer, a ``kill -9``) is a system
failure: its job is retried, up to ``max_retries`` times. Locally a dead worker breaks the
whole pool, so every job running in it is lost with it; the pool is replaced and all of them
are run again (a job lost twice then runs alone, so that it cannot take others down with it
again, and has the memory of the machine to itself). On Ray, Ray's own task retries do this
(``max_retries``; application errors are never retried). When the driver is interrupted
(Ctrl-C, SIGTERM) the workers are terminated before it exits; a worker whose driver was
killed outright (SIGKILL) notices that its parent is gone and exits too.

A job may report its progress with :func:`report_progress` (the runner's per-generation
row); the executor hands each report to the driver's ``progress(item, payload)``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import threading
import traceback
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from ..core.errors import UserError

EXECUTORS = ("local", "ray")
# Thread pools of numerical libraries: one thread per job, since jobs already fill the cores.
_SINGLE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
# Times a job lost with its worker is run again before it is reported as failed.
MAX_RETRIES = 2
# Seconds between the driver's looks at progress reports while jobs run.
POLL_SECONDS = 0.5
# Seconds to wait for a Ray cluster's address to answer before giving up.
CONNECT_TIMEOUT = 5.0


@dataclass(frozen=True)
class JobFailure:
    """A job that did not return: its error on one line, and the full traceback."""

    error: str
    traceback: str = ""


# In a worker: where progress reports go (a queue-like object with put_nowait) and the token
# of the job running now.
_SINK = None
_TOKEN = None


def report_progress(payload: Any) -> None:
    """Send ``payload`` (small, picklable) to the driver as progress of the job running here."""
    if _SINK is None or _TOKEN is None:
        return
    try:
        put = getattr(_SINK, "put_nowait", None) or _SINK.put
        put((_TOKEN, payload))
    except Exception:  # progress is best effort: a full or closed channel never fails a job
        pass


def call_job(function: Callable[[Any], Any], item: Any, token: Any = None, sink=None) -> Any:
    """``function(item)``, with an exception turned into a :class:`JobFailure`.

    ``token`` labels this job's progress reports; ``sink`` receives them (if not set already
    by the worker's initializer).
    """
    global _SINK, _TOKEN
    _TOKEN = token
    if sink is not None:
        _SINK = sink
    try:
        return function(item)
    except Exception as error:  # a failing job is reported, never raised in a worker
        message = f"{type(error).__name__}: {error}".splitlines()[0]
        return JobFailure(error=message, traceback=traceback.format_exc())
    finally:
        _TOKEN = None


def _watch_parent(parent: int) -> None:
    """Exit this worker once the process that started it is gone (its driver was killed)."""
    while True:
        threading.Event().wait(1.0)
        if os.getppid() != parent:
            os._exit(1)


def _init_worker(parent: int, sink=None) -> None:
    global _SINK
    # Ctrl-C reaches the whole process group; the driver alone handles it and stops the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    _SINK = sink


def _single_thread_environment() -> None:
    for name in _SINGLE_THREAD:
        os.environ.setdefault(name, "1")


class Jobs:
    """The jobs of one :meth:`Executor.map_unordered` call: those waiting (``queue``, each
    ``(token, item)``, the token its place in ``items``), those running (``running``: a
    handle of the executor's -> ``(token, item)``), and the caller's hooks."""

    def __init__(self, items: Iterable[Any], started=None, progress=None, lost=None) -> None:
        self.queue = deque(enumerate(items))
        self.running: dict = {}
        self._items: dict[int, Any] = {}  # token -> item, of the running jobs
        self.started, self.progress, self.lost = started, progress, lost

    def start(self, handle: Any, token: int, item: Any) -> None:
        """Job ``token`` is running now, as ``handle``."""
        self.running[handle] = (token, item)
        self._items[token] = item
        if self.started is not None:
            self.started(item)

    def end(self, handle: Any) -> tuple[int, Any]:
        """Job ``handle`` is no longer running: its ``(token, item)``."""
        token, item = self.running.pop(handle)
        self._items.pop(token, None)
        return token, item

    def report(self, reports: list[tuple[int, Any]]) -> None:
        """Hand each ``(token, payload)`` report of a running job to ``progress``."""
        for token, payload in reports:
            if self.progress is not None and token in self._items:
                self.progress(self._items[token], payload)


class Executor(ABC):
    """What runs a folder's jobs: :meth:`map_unordered` yields each job's result as it
    finishes, ``workers`` at a time; :meth:`close` stops what still runs. A running job's
    reports (:func:`report_progress`) reach ``progress`` through :meth:`_reports`."""

    name: str
    workers: int

    def map_unordered(
        self,
        function: Callable[[Any], Any],
        items: Iterable[Any],
        started=None,
        progress=None,
        lost=None,
    ) -> Iterator[tuple[Any, Any]]:
        """Yield ``(item, function(item) or JobFailure)`` as jobs finish, ``workers`` at a time.

        ``started(item)`` is called when a job is handed to a worker, ``progress(item,
        payload)`` for each report of a running job, and ``lost(item, losses)`` when a job was
        lost with a worker and will be run again.
        """
        yield from self._run(function, Jobs(items, started, progress, lost))

    @abstractmethod
    def _run(self, function: Callable[[Any], Any], jobs: Jobs) -> Iterator[tuple[Any, Any]]:
        """Run ``jobs`` (:meth:`map_unordered`)."""

    @abstractmethod
    def close(self) -> None:
        """Stop now, cancelling or terminating jobs still running."""

    def _reports(self) -> list[tuple[int, Any]]:
        """The ``(token, payload)`` reports of running jobs that arrived since the last call."""
        return []

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(Executor):
    """A pool of ``workers`` processes (``spawn``: safe with MuJoCo and threads)."""

    name = "local"

    def __init__(self, workers: int | None = None, max_retries: int = MAX_RETRIES) -> None:
        self.workers = int(workers or os.cpu_count() or 1)
        self.max_retries = int(max_retries)
        self._pool = None
        self._events = None

    def _start(self):
        _single_thread_environment()
        context = multiprocessing.get_context("spawn")
        # A SimpleQueue writes at put(): a job's reports are in the pipe before its result.
        self._events = context.SimpleQueue()
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=context,
            initializer=_init_worker,
            initargs=(os.getpid(), self._events),
        )
        return self._pool

    def worker_pids(self) -> list[int]:
        """The process ids of the pool's workers (started so far)."""
        processes = getattr(self._pool, "_processes", None) or {}
        return sorted(processes)

    def _reports(self) -> list[tuple[int, Any]]:
        events, reports = self._events, list[tuple[int, Any]]()
        if events is None:
            return reports
        try:
            while not events.empty():
                reports.append(events.get())
        except (OSError, EOFError, ValueError):  # the pool broke meanwhile: the rest are lost
            pass
        return reports

    def _run(self, function: Callable[[Any], Any], jobs: Jobs) -> Iterator[tuple[Any, Any]]:
        queue, running = jobs.queue, jobs.running  # running: future -> (token, item)
        losses: dict[int, int] = {}
        alone = False  # a job lost twice runs with no other
        pool = self._pool or self._start()
        while queue or running:
            # A worker that died since the last wait may have broken the pool before any of its
            # futures says so: submit() then raises, and the job stays first in the queue.
            refused = False
            while queue and len(running) < self.workers and not alone:
                token, item = queue[0]
                if losses.get(token, 0) >= 2:
                    if running:
                        break
                    alone = True
                try:
                    future = pool.submit(call_job, function, item, token)
                except BrokenProcessPool:
                    refused = True
                    break
                queue.popleft()
                jobs.start(future, token, item)
            done: set[Future] = set()
            if not refused:
                done, _ = wait(running, timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
            jobs.report(self._reports())  # always: a full pipe would block the workers
            broken: list[tuple[int, Any]] = []
            for item, outcome in _collect(jobs, done, broken):
                alone = False
                yield item, outcome
            if not broken and not refused:
                continue
            # A dead worker breaks the pool: every job still running in it is lost as well.
            yield from _collect(jobs, list(running), broken)
            alone = False
            self.close()
            pool = self._start()
            again = []
            for token, item in sorted(broken, key=lambda pair: pair[0]):
                losses[token] = losses.get(token, 0) + 1
                if losses[token] > self.max_retries:
                    yield (
                        item,
                        JobFailure(
                            f"a worker process died while running this job ({losses[token]} times; "
                            "out of memory?); not retried"
                        ),
                    )
                    continue
                again.append((token, item))
                if jobs.lost is not None:
                    jobs.lost(item, losses[token])
            queue.extendleft(reversed(again))

    def close(self) -> None:
        """Stop the pool now, terminating jobs still running."""
        pool, self._pool = self._pool, None
        events, self._events = self._events, None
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
        if events is not None:
            events.close()


def _collect(jobs: Jobs, futures: Iterable[Future], broken: list) -> Iterator[tuple[Any, Any]]:
    """The ``(item, outcome)`` of each of ``futures`` (done), which end; a job lost with a
    broken pool is appended to ``broken`` as ``(token, item)`` instead."""
    for future in futures:
        token, item = jobs.end(future)
        try:
            outcome = future.result()
        except BrokenProcessPool:
            broken.append((token, item))
            continue
        yield item, outcome


def _ray():
    try:
        import ray
    except ImportError:
        raise UserError(
            "the ray executor needs Ray: pip install 'omopso-rl[ray]' (or: pip install 'ray[default]')"
        ) from None
    return ray


def require_ray() -> None:
    """A one-line UserError where Ray is not installed (before a folder is written)."""
    _ray()


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Raise a one-line UserError unless something answers at the Ray address ``address``
    (``HOST:PORT`` or ``ray://HOST:PORT``) within ``timeout`` seconds.

    ``ray.init`` retries an address where nothing listens for minutes, printing Ray's own log
    lines; this look comes first. ``auto`` and ``local`` are left to Ray.
    """
    if address in ("auto", "local"):
        return
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not host or not port.isdigit():
        raise UserError(f"a Ray address is HOST:PORT, ray://HOST:PORT or auto, not {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except (OSError, OverflowError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error) or type(error).__name__
        raise UserError(
            f"cannot reach the Ray cluster at {address} ({reason}, within {timeout:g} s); "
            "start it (ray start --head) or check the address"
        ) from None


class RayExecutor(Executor):
    """Each job a Ray task on a local instance (``address=None``) or an existing cluster."""

    name = "ray"

    def __init__(
        self,
        workers: int | None = None,
        address: str | None = None,
        max_retries: int = MAX_RETRIES,
        connect_timeout: float = CONNECT_TIMEOUT,
    ) -> None:
        self.ray = _ray()
        self.address = address
        self._started = False
        _single_thread_environment()
        if not self.ray.is_initialized():
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None:
                options["num_cpus"] = int(workers or os.cpu_count() or 1)
            else:
                check_reachable(address, connect_timeout)
            try:
                self.ray.init(address=address, **options)
            except ConnectionError as error:
                raise UserError(f"cannot reach the Ray cluster at {address}: {error}") from None
            self._started = True
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        self.workers = int(workers or cpus)
        # A worker that dies is retried by Ray (max_retries); a job's own exception is caught
        # by call_job and returned, and never retried (retry_exceptions=False).
        self.max_retries = int(max_retries)
        self._task = self.ray.remote(
            num_cpus=1, max_retries=self.max_retries, retry_exceptions=False
        )(call_job)
        self._refs: dict = {}
        self._events = None

    def _sink(self):
        if self._events is None:
            from ray.util.queue import Queue

            self._events = Queue(maxsize=10_000)
        return self._events

    def _reports(self) -> list[tuple[int, Any]]:
        if self._events is None:
            return []
        try:
            return list(self._events.get_nowait_batch(self._events.qsize()))
        except Exception:  # nothing, or the queue's actor is gone: progress is best effort
            return []

    def _run(self, function: Callable[[Any], Any], jobs: Jobs) -> Iterator[tuple[Any, Any]]:
        """The jobs as Ray tasks (Ray retries lost ones itself, so ``lost`` is never called)."""
        ray = self.ray
        queue, running = jobs.queue, jobs.running  # running: object ref -> (token, item)
        self._refs = running  # what close() cancels
        sink = self._sink() if jobs.progress is not None else None
        while queue or running:
            while queue and len(running) < self.workers:
                token, item = queue.popleft()
                jobs.start(self._task.remote(function, item, token, sink), token, item)
            done, _ = ray.wait(list(running), num_returns=1, timeout=POLL_SECONDS)
            if jobs.progress is not None:
                jobs.report(self._reports())
            for ref in done:
                token, item = jobs.end(ref)
                try:
                    result = ray.get(ref)
                except Exception as error:  # the task's worker died more than max_retries times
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
        if self._events is not None:
            try:
                self._events.shutdown()
            except Exception:  # already gone with the cluster
                pass
            self._events = None
        if self._started:
            self.ray.shutdown()
            self._started = False


def make_executor(name: str, workers: int | None = None, address: str | None = None) -> Executor:
    """The executor ``name`` (``local`` or ``ray``) with ``workers`` parallel jobs."""
    if name == "local":
        if address is not None:
            raise UserError("--address is for the ray executor; add --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, address)
    raise UserError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
