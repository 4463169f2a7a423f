"""A worker killed mid-job: replaced, its jobs run again with bounded retries, locally and
on Ray.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest
from safety_setup import (
    Recorder,
    same_runs,
    write_study,
)

from omopso_rl.jobs.executors import JobFailure, LocalExecutor
from omopso_rl.study import load_study, run_study

# --------------------------------------------------------------------------------------------
# (12) a worker killed mid-job


def _slow(item):
    folder, value = item
    Path(folder, f"{value}.{os.getpid()}.{time.monotonic_ns()}").write_text("")
    time.sleep(1.0)
    if value == 5:
        raise ValueError("five is bad")
    return value * value


def _started(folder: Path, value: int) -> list[Path]:
    return list(folder.glob(f"{value}.*"))


@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_every_lost_job_run_again(tmp_path):
    import threading

    items = [(str(tmp_path), v) for v in range(6)]
    lost = []
    pids = {}

    def kill_the_worker_of_job_2():  # once jobs 2 and 3 run, one on each worker
        deadline = time.monotonic() + 120
        while not (_started(tmp_path, 2) and _started(tmp_path, 3)):
            if time.monotonic() > deadline:
                return
            time.sleep(0.01)
        pids["killed"] = int(_started(tmp_path, 2)[0].name.split(".")[1])
        pids["workers"] = executor.worker_pids()
        os.kill(pids["killed"], signal.SIGKILL)

    with LocalExecutor(2) as executor:
        killer = threading.Thread(target=kill_the_worker_of_job_2)
        killer.start()
        outcomes = {
            item[1]: outcome
            for item, outcome in executor.map_unordered(
                _slow, items, lost=lambda item, n: lost.append((item[1], n))
            )
        }
        killer.join()
    assert pids["killed"] in pids["workers"]
    assert {v: o for v, o in outcomes.items() if v != 5} == {v: v * v for v in range(5)}
    # a job's own exception: reported, run once, never retried
    assert isinstance(outcomes[5], JobFailure) and outcomes[5].error == "ValueError: five is bad"
    assert len(_started(tmp_path, 5)) == 1
    # the killed worker's job and the one on the surviving worker both ran again
    assert sorted(lost) == [(2, 1), (3, 1)]
    assert len(_started(tmp_path, 2)) == 2 and len(_started(tmp_path, 3)) == 2


def _kill_self(item):
    folder, value = item
    Path(folder, f"{value}.{os.getpid()}.{time.monotonic_ns()}").write_text("")
    if value == 0:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2)
    return value


@pytest.mark.slow
def test_a_job_that_kills_its_worker_every_time_fails_after_bounded_retries(tmp_path):
    items = [(str(tmp_path), v) for v in range(3)]
    with LocalExecutor(2, max_retries=2) as executor:
        outcomes = {item[1]: outcome for item, outcome in executor.map_unordered(_kill_self, items)}
    assert isinstance(outcomes[0], JobFailure) and "3 times" in outcomes[0].error
    assert len(_started(tmp_path, 0)) == 3  # once, then max_retries more
    assert outcomes[1] == 1 and outcomes[2] == 2  # the others finish, whatever ran beside it


def _square(item):
    return item * item


@pytest.mark.slow
def test_a_pool_broken_before_its_futures_say_so_is_restarted_without_a_loss(monkeypatch):
    # A worker's death marks the pool broken a moment before its futures report it, and a
    # submit() in that moment raises BrokenProcessPool. No real kill can be timed into that
    # moment, so a wrapper around the real pool refuses the third submit as such a pool would.
    from concurrent.futures.process import BrokenProcessPool

    executor = LocalExecutor(2)
    start = executor._start
    state = {"submits": 0, "pools": 0}

    class RefusingOnce:
        def __init__(self, pool):
            self.pool = pool

        def submit(self, *args, **kwargs):
            state["submits"] += 1
            if state["submits"] == 3:
                raise BrokenProcessPool("a child process terminated abruptly")
            return self.pool.submit(*args, **kwargs)

    def start_refusing():
        state["pools"] += 1
        return RefusingOnce(start())

    monkeypatch.setattr(executor, "_start", start_refusing)
    lost = []
    try:
        outcomes = dict(executor.map_unordered(_square, range(6), lost=lambda i, n: lost.append(i)))
    finally:
        executor.close()
    assert outcomes == {i: i * i for i in range(6)}
    assert state["pools"] == 2  # the refusing pool was replaced
    assert lost == []  # the refused job never started, and the two running ones finished


@pytest.mark.slow
def test_a_study_survives_a_worker_killed_mid_job(tmp_path, reference):
    source = write_study(tmp_path)
    executor = LocalExecutor(2)
    state = {"killed": None}

    def kill_a_worker():  # on the first progress report of a running job
        if state["killed"] is None:
            state["killed"] = executor.worker_pids()[0]
            os.kill(state["killed"], signal.SIGKILL)

    progress = Recorder(on_progress=kill_a_worker)
    try:
        result = run_study(
            load_study(source), tmp_path / "out", executor=executor, progress=progress
        )
    finally:
        executor.close()
    assert state["killed"] is not None
    assert result.ok and len(result.completed) == 4
    assert any(event[0] == "lost" for event in progress.events)
    assert not (tmp_path / "out" / "failures.json").exists()
    same_runs(reference, tmp_path / "out")


@pytest.mark.slow
def test_ray_retries_a_killed_worker_but_not_a_job_error(tmp_path):
    ray = pytest.importorskip("ray")
    import threading

    from omopso_rl.jobs.executors import RayExecutor

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # tests are not installed

    def kill_first_attempt():
        deadline = time.monotonic() + 120
        while not _started(tmp_path, 1) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(int(_started(tmp_path, 1)[0].name.split(".")[1]), signal.SIGKILL)

    killer = threading.Thread(target=kill_first_attempt)
    killer.start()
    with RayExecutor(2) as executor:
        assert executor._task._default_options["retry_exceptions"] is False
        items = [(str(tmp_path), v) for v in (1, 5)]
        outcomes = {item[1]: outcome for item, outcome in executor.map_unordered(_slow, items)}
    killer.join()
    assert outcomes[1] == 1 and len(_started(tmp_path, 1)) == 2
    assert isinstance(outcomes[5], JobFailure) and len(_started(tmp_path, 5)) == 1
