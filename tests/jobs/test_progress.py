"""Progress: live bars on a terminal, plain rate-limited lines in a log, job progress across
processes."""

from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass

import pytest

from omopso_rl.jobs.executors import JobFailure, LocalExecutor
from omopso_rl.jobs.progress import JobsProgress, RunProgress, duration
from omopso_rl.study import load_study, run_study


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@dataclass(frozen=True)
class FakeJob:
    label: str


def row(generation: int, wall: float) -> dict:
    return {
        "generation": generation,
        "evaluations": 10 * (generation + 1),
        "episodes": 10 * (generation + 1),
        "steps": 1000 * (generation + 1),
        "diverged": 0,
        "wall_time_s": wall,
        "front_size": 3,
    }


def test_duration_text():
    assert [duration(s) for s in (0, 12.4, 185, 3725)] == ["0s", "12s", "3m05s", "1h02m"]


def test_a_run_in_a_log_writes_plain_lines_at_a_sane_rate():
    stream, clock = io.StringIO(), Clock()
    progress = RunProgress(11, stream=stream, terminal=False, interval=30.0, clock=clock)
    for g in range(11):
        clock.now = 10.0 * g  # a generation every 10 s: a line at most every 30 s
        progress(row(g, 10.0 * (g + 1)))
    progress.close()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 5  # generations 1, 4, 7, 10 and the last one
    assert lines[0] == "run: generation 1/11, 100 steps/s, 1m40s left, 10 evaluations, front 3"
    assert lines[-1].startswith("run: generation 11/11") and "0s left" in lines[-1]


def test_a_run_that_trains_on_its_own_shows_its_steps():
    stream = io.StringIO()
    progress = RunProgress(11, stream=stream, terminal=False, interval=0.0, clock=Clock())
    progress({**row(0, 10.0), "steps": 250, "budget_steps": 1000})
    progress({**row(1, 20.0), "steps": 500, "budget_steps": 1000})
    lines = stream.getvalue().splitlines()
    assert lines[-1] == "run: steps 500/1,000, 25 steps/s, 20s left, 20 evaluations, front 3"
    bar = io.StringIO()
    progress = RunProgress(11, stream=bar, terminal=True)
    progress({**row(0, 10.0), "steps": 250, "budget_steps": 1000})
    progress({**row(0, 20.0), "steps": 600, "budget_steps": 1000})
    assert progress.bar.total == 1000 and progress.bar.n == 600
    progress.close()


def test_jobs_in_a_log_write_one_line_per_event_and_rate_limited_progress():
    stream, clock = io.StringIO(), Clock()
    progress = JobsProgress(
        4, 1, stream=stream, terminal=False, interval=60.0, clock=clock, desc="study"
    )
    a, b = FakeJob("env a trial 0"), FakeJob("env b trial 0")
    progress.started(a, 10)
    progress.started(b, 10)
    for g in range(10):
        clock.now = 20.0 * g
        progress.job_progress(a, row(g, 20.0 * (g + 1)))
    progress.finished(a)
    progress.lost(b, 1)
    progress.started(b, 10)
    progress.finished(b, JobFailure("ValueError: bad"))
    progress.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines[0] == "study: started env a trial 0 (1/4 done, 1 running)"
    assert lines[1] == "study: started env b trial 0 (1/4 done, 2 running)"
    progress_lines = [line for line in lines if "generation" in line]
    assert len(progress_lines) == 4  # at 0, 60, 120 and 180 s
    assert progress_lines[0] == "study: env a trial 0: generation 1/10, 50 steps/s, 3m00s left"
    assert any(
        line.startswith("study: finished env a trial 0 (2/4 done, 1 running") for line in lines
    )
    assert any("lost env b trial 0 with its worker process (1 time(s))" in line for line in lines)
    assert lines[-1] == "study: failed: env b trial 0: ValueError: bad"


class KindJob:
    def __init__(self, env_id: str, algorithm: str, trial: int) -> None:
        self.env_id, self.algorithm, self.trial = env_id, algorithm, trial
        self.label = f"{env_id} {algorithm} trial {trial}"


def test_the_time_left_is_guessed_from_jobs_of_the_same_kind():
    stream, clock = io.StringIO(), Clock()
    jobs = [KindJob("a", "x", t) for t in range(3)] + [KindJob("b", "x", t) for t in range(2)]
    progress = JobsProgress(
        5, 0, stream=stream, terminal=False, clock=clock, desc="study", pending=jobs
    )
    for job, seconds in zip(jobs[:2] + jobs[3:4], (100.0, 100.0, 300.0), strict=True):
        progress.started(job, 1)
        clock.now += seconds
        progress.finished(job)
    # left: one job of a (100 s) and one of b (300 s), one at a time; the mean of every job
    # so far would say 2 x 500 / 3 s
    assert progress._counts() == "3/5 done, 0 running, about 6m40s left"
    progress.started(jobs[2], 1)
    progress.started(jobs[4], 1)
    # both run side by side for 50 s: 50 s and 250 s of work left, divided by the jobs run
    # side by side on average (600 s of work in 550 s)
    clock.now += 50.0
    assert progress._counts().endswith("about 4m35s left")
    progress.close()
    no_kind = JobsProgress(3, 0, stream=io.StringIO(), terminal=False, clock=Clock())
    no_kind.started(FakeJob("one"), 1)
    no_kind.clock.now = 30.0
    no_kind.finished(FakeJob("one"))
    assert no_kind._counts() == "1/3 done, 0 running, about 1m00s left"


def test_jobs_on_a_terminal_show_a_bar_per_running_job():
    stream = io.StringIO()
    progress = JobsProgress(2, 0, stream=stream, terminal=True, desc="study")
    job = FakeJob("mo-swimmer-v5 nsga2 trial 0")
    progress.started(job, 4)
    progress.job_progress(job, row(1, 2.0))
    text = stream.getvalue()
    assert "mo-swimmer-v5 nsga2 trial 0" in text and "2/4" in text and "gen" in text
    progress.finished(job)
    progress.close()
    assert "1/2" in stream.getvalue()


class Recorder:
    def __init__(self) -> None:
        self.rows: dict[str, list[int]] = {}

    def started(self, job, total):
        self.rows.setdefault(job.label, [])

    def job_progress(self, job, row):
        self.rows[job.label].append(row["generation"])

    def finished(self, job, failure=None):
        pass

    def lost(self, job, losses):
        pass

    def note(self, text):
        pass

    def close(self):
        pass


@pytest.mark.slow
def test_each_jobs_generations_reach_the_driver_from_the_worker_processes(tmp_path):
    source = tmp_path / "s.toml"
    source.write_text(
        textwrap.dedent(
            """
            [study]
            seed = 1
            environments = ["mo-swimmer-v5"]
            algorithms = ["nsga2", "moead"]
            trials = 1
            [run]
            pop_size = 4
            generations = 3
            episodes = 1
            max_episode_steps = 200
            """
        )
    )
    recorder = Recorder()
    with LocalExecutor(2) as executor:
        result = run_study(
            load_study(source), tmp_path / "out", executor=executor, progress=recorder
        )
    assert result.ok
    assert recorder.rows == {
        "mo-swimmer-v5 nsga2 trial 0": [0, 1, 2, 3],
        "mo-swimmer-v5 moead trial 0": [0, 1, 2, 3],
    }
