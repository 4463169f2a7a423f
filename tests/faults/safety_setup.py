"""What the safety tests share: a tiny run and study, and their checks."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
from cli_checks import one_line
from tiny_study import TINY_STUDY

from omopso_rl.run.folder import load_run

TINY_RUN = ["--pop-size", "4", "--generations", "1", "--episodes", "1"]
TINY_RUN += ["--max-episode-steps", "20", "--quiet"]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    one_line(err, *fragments)


def write_study(folder: Path, text: str = TINY_STUDY, name: str = "tiny.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def same_runs(first: Path, second: Path) -> None:
    runs = sorted(p.relative_to(first) for p in (first / "runs").glob("*/*/trial_*"))
    assert len(runs) == 4
    assert runs == sorted(p.relative_to(second) for p in (second / "runs").glob("*/*/trial_*"))
    for run in runs:
        for name in ("front.csv", "history_fronts.csv"):
            assert (first / run / name).read_bytes() == (second / run / name).read_bytes(), run
        np.testing.assert_array_equal(load_run(first / run).weights, load_run(second / run).weights)


def run_folders(out: Path) -> list[Path]:
    return list((out / "runs").glob("*/*/trial_*")) if (out / "runs").is_dir() else []


def no_search(monkeypatch):
    """Make any search fail loudly: the checks must come before it."""

    def refuse(*args, **kwargs):
        raise AssertionError("the search started before the output was checked")

    monkeypatch.setattr("omopso_rl.run.runner.run", refuse)


class Recorder:
    """A JobsProgress stand-in that runs ``action`` after the first finished job."""

    def __init__(self, action=None, on_progress=None) -> None:
        self.action, self.on_progress = action, on_progress
        self.rows: list = []
        self.events: list = []

    def started(self, job, total):
        self.events.append(("started", job.label))

    def job_progress(self, job, row):
        self.rows.append((job.label, row["generation"]))
        if self.on_progress is not None:
            self.on_progress()

    def finished(self, job, failure=None):
        self.events.append(("finished", job.label, failure))
        if self.action is not None:
            action, self.action = self.action, None
            action()

    def lost(self, job, losses):
        self.events.append(("lost", job.label, losses))

    def note(self, text):
        self.events.append(("note", text))

    def close(self):
        pass
