"""An executor that runs jobs one after another in the test's own process.

The reference for the other executors (a study's results must not depend on the executor), and
a way to count the jobs a study or an analysis hands out.
"""

from __future__ import annotations

from omopso_rl.jobs.executors import call_job


class SerialExecutor:
    """Jobs one after another in this process; ``calls`` counts them."""

    workers = 1

    def __init__(self) -> None:
        self.calls = 0

    def map_unordered(self, function, items, started=None, progress=None, lost=None):
        for item in items:
            self.calls += 1
            if started is not None:
                started(item)
            yield item, call_job(function, item)

    def close(self) -> None:
        pass
