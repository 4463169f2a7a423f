"""A job folder's ``budgets.csv``: the evaluations, episodes, environment steps and diverged
episodes of every finished run, read from its ``history.csv``."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Protocol, TypeVar

from ..run.outputs import write_text_atomic

BUDGETS_FILE = "budgets.csv"
BUDGET_FIELDS = ("evaluations", "episodes", "steps", "diverged")


class _Job(Protocol):
    def folder(self, out: Path) -> Path: ...


JobT = TypeVar("JobT", bound=_Job)


def read_budget(folder: Path) -> dict[str, int] | None:
    """Final evaluations, episodes, steps and diverged episodes of a run folder (None if absent)."""
    path = Path(folder) / "history.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as handle:
        last = list(csv.DictReader(handle))[-1]
    return {k: int(last[k]) for k in BUDGET_FIELDS}


def budget_rows(jobs: Iterable[JobT], out: Path, key: Callable[[JobT], dict]) -> list[dict]:
    """One row ``{**key(job), evaluations, episodes, steps, diverged}`` per finished job."""
    rows = []
    for job in jobs:
        budget = read_budget(job.folder(out))
        if budget is not None:
            rows.append({**key(job), **budget})
    return rows


def write_budgets(rows: list[dict], out: Path, columns: Sequence[str]) -> Path:
    """Write ``rows`` as ``out/budgets.csv``, atomically."""
    stream = io.StringIO(newline="")
    writer = csv.DictWriter(stream, fieldnames=list(columns))
    writer.writeheader()
    writer.writerows(rows)
    return write_text_atomic(Path(out) / BUDGETS_FILE, stream.getvalue())
