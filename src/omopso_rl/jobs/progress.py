"""Progress on stderr: live bars on a terminal, one plain line per event in a log file.

On a terminal (stderr is a tty) a run shows a tqdm bar over its generations, and a set of
jobs a bar over the jobs plus one bar per running job (its generation, rate and time left).
Anywhere else (stderr redirected to a file) nothing is redrawn: each event is one line (a job
started, finished, failed or was lost with its worker), and a running job's progress at most
once per ``interval`` seconds, so that a long study writes a readable log.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

from tqdm import tqdm


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def duration(seconds: float) -> str:
    """``"1h02m"``, ``"3m05s"`` or ``"12s"``."""
    seconds = max(0, int(round(seconds)))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours}h{minutes:02d}m"
    return f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"


class GenerationRate:
    """Generations done, their rate and the time left of one run, from its history rows."""

    def __init__(self, total: int) -> None:
        self.total = int(total)
        self.row: dict | None = None

    def update(self, row: dict) -> None:
        self.row = row

    def text(self) -> str:
        row = self.row
        if row is None:
            return f"generation 0/{self.total}"
        if "budget_steps" in row:  # an algorithm that trains on its own: its steps
            return self._steps_text(row)
        done = int(row["generation"]) + 1
        elapsed = float(row.get("wall_time_s", 0.0))
        parts = [f"generation {done}/{self.total}"]
        if elapsed > 0:
            parts.append(f"{row['steps'] / elapsed:,.0f} steps/s")
            parts.append(f"{duration(elapsed / done * (self.total - done))} left")
        return ", ".join(parts)

    @staticmethod
    def _steps_text(row: dict) -> str:
        steps, budget = int(row["steps"]), int(row["budget_steps"])
        elapsed = float(row.get("wall_time_s", 0.0))
        parts = [f"steps {steps:,}/{budget:,}"]
        if elapsed > 0 and steps > 0:
            parts.append(f"{steps / elapsed:,.0f} steps/s")
            parts.append(f"{duration(elapsed / steps * max(0, budget - steps))} left")
        return ", ".join(parts)


class RunProgress:
    """The progress of one run: a callable taking the runner's per-generation rows."""

    def __init__(
        self,
        total: int,
        stream: TextIO | None = None,
        terminal: bool | None = None,
        interval: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = stream or sys.stderr
        self.terminal = _is_terminal(self.stream) if terminal is None else terminal
        self.rate = GenerationRate(total)
        self.interval = interval
        self.clock = clock
        self._last: float | None = None
        self.bar: tqdm | None = None  # created on the first generation

    def __call__(self, row: dict) -> None:
        self.rate.update(row)
        by_steps = "budget_steps" in row  # an algorithm that trains on its own (PGMORL)
        if self.terminal:
            if self.bar is None:  # created on the first generation, after all checks passed
                self.bar = tqdm(
                    total=row["budget_steps"] if by_steps else self.rate.total,
                    unit="step" if by_steps else "gen",
                    unit_scale=by_steps,
                    file=self.stream,
                    dynamic_ncols=True,
                )
            if by_steps:
                self.bar.set_postfix(
                    round=row["generation"], front=row["front_size"], refresh=False
                )
                self.bar.update(int(row["steps"]) - self.bar.n)
                return
            self.bar.set_postfix(
                evals=f"{row['evaluations']:,}",
                steps=f"{row['steps']:,}",
                front=row["front_size"],
                refresh=False,
            )
            self.bar.update(1)
            return
        now = self.clock()
        last = not by_steps and int(row["generation"]) + 1 == self.rate.total
        if last or self._last is None or now - self._last >= self.interval:
            self._last = now
            print(
                f"run: {self.rate.text()}, {row['evaluations']:,} evaluations, "
                f"front {row['front_size']}",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _kind(job) -> tuple:
    """What the time of a job is guessed from: its environment and algorithm, where it has them."""
    return (getattr(job, "env_id", None), getattr(job, "algorithm", None))


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


class JobsProgress:
    """Jobs done, running, failed and lost, and each running job's own progress.

    The time left is guessed from the jobs that finished in this invocation. Given the jobs
    still to run (``pending``), each is guessed to take as long as those of its environment and
    algorithm did (else of its environment, else of any kind), less what a running one has had,
    and the sum is divided by the number of jobs that ran side by side on average; else every
    job left is taken to cost the mean so far.
    """

    def __init__(
        self,
        total: int,
        done: int,
        quiet: bool = False,
        desc: str = "study",
        stream: TextIO | None = None,
        terminal: bool | None = None,
        interval: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
        pending: Sequence | None = None,
    ) -> None:
        self.stream = stream or sys.stderr
        self.terminal = _is_terminal(self.stream) if terminal is None else terminal
        self.quiet = quiet
        self.desc = desc
        self.total, self.done = total, done
        self.running = 0
        self.failed = 0
        self.interval = interval
        self.clock = clock
        self.start = clock()
        self.finished_now = 0
        self.jobs: dict[Any, dict] = {}  # running job -> its rate, bar and last line time
        self.pending = None if pending is None else list(pending)
        self.ended: set = set()  # the jobs of pending that finished (or failed)
        self.began: dict[Any, float] = {}  # running job -> when it started
        self.seconds: dict[tuple, list[float]] = {}  # kind -> how long its finished jobs took
        self.bar = None
        if self.terminal and not quiet:
            self.bar = tqdm(
                total=total,
                initial=done,
                unit="run",
                file=self.stream,
                dynamic_ncols=True,
                desc=desc,
            )
            self._show()

    # --- output ---

    def _line(self, text: str) -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(f"{self.desc}: {text}", file=self.stream, flush=True)

    def _show(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix(running=self.running, failed=self.failed, refresh=True)

    def _counts(self) -> str:
        text = f"{self.done}/{self.total} done, {self.running} running"
        if self.failed:
            text += f", {self.failed} failed"
        if self.finished_now:
            text += f", about {duration(self._left())} left"
        return text

    def _left(self) -> float:
        """Seconds left, guessed (see the class)."""
        now = self.clock()
        if self.pending is None or not self.seconds:
            return (self.total - self.done) * (now - self.start) / self.finished_now
        every = [t for times in self.seconds.values() for t in times]
        work = 0.0
        for job in self.pending:
            if job in self.ended:
                continue
            env = _kind(job)[0]
            same_env = [t for kind, times in self.seconds.items() if kind[0] == env for t in times]
            guesses = (_mean(self.seconds.get(_kind(job), [])), _mean(same_env), _mean(every))
            guess = next(g for g in guesses if g is not None)
            if job in self.began:
                guess = max(0.0, guess - (now - self.began[job]))
            work += guess
        busy = sum(every) + sum(now - began for began in self.began.values())
        side_by_side = busy / (now - self.start) if now > self.start else 1.0
        return work / max(side_by_side, 1.0)

    # --- events ---

    def started(self, job, total_generations: int | None = None) -> None:
        self.running += 1
        self.began[job] = self.clock()
        entry = {"rate": GenerationRate(total_generations or 0), "last": None, "bar": None}
        self.jobs[job] = entry
        if self.bar is not None and total_generations:
            entry["bar"] = tqdm(
                total=total_generations,
                unit="gen",
                file=self.stream,
                dynamic_ncols=True,
                desc=f"  {job.label}",
                position=len(self.jobs),
                leave=False,
            )
        elif self.bar is None:
            self._line(f"started {job.label} ({self._counts()})")
        self._show()

    def job_progress(self, job, row: dict) -> None:
        entry = self.jobs.get(job)
        if entry is None:
            return
        entry["rate"].update(row)
        if entry["bar"] is not None and "budget_steps" in row:  # a bar over its steps
            entry["bar"].total = int(row["budget_steps"])
            entry["bar"].n = int(row["steps"])
            entry["bar"].refresh()
            return
        if entry["bar"] is not None:
            entry["bar"].n = int(row["generation"]) + 1
            entry["bar"].set_postfix(steps=f"{row['steps']:,}", refresh=False)
            entry["bar"].refresh()
            return
        if self.bar is not None:
            return
        now = self.clock()
        if entry["last"] is None or now - entry["last"] >= self.interval:
            entry["last"] = now
            self._line(f"{job.label}: {entry['rate'].text()}")

    def _end(self, job) -> None:
        self.running -= 1
        self.began.pop(job, None)
        entry = self.jobs.pop(job, None)
        if entry is not None and entry["bar"] is not None:
            entry["bar"].close()

    def finished(self, job, failure=None) -> None:
        began = self.began.get(job)
        if began is not None:
            self.seconds.setdefault(_kind(job), []).append(self.clock() - began)
        self.ended.add(job)
        self._end(job)
        self.done += 1
        self.finished_now += 1
        if failure is not None:
            self.failed += 1
            self._line(f"failed: {job.label}: {failure.error}")
        elif self.bar is None:
            self._line(f"finished {job.label} ({self._counts()})")
        if self.bar is not None:
            self.bar.update(1)
        self._show()

    def lost(self, job, losses: int) -> None:
        self._end(job)
        self._line(f"lost {job.label} with its worker process ({losses} time(s)); running it again")
        self._show()

    def note(self, text: str) -> None:
        self._line(text)

    def close(self) -> None:
        for entry in self.jobs.values():
            if entry["bar"] is not None:
                entry["bar"].close()
        if self.bar is not None:
            self.bar.close()
