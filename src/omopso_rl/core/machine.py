"""What this machine offers a run: its usable cores, its available memory, and how many worker
processes fit in both."""

from __future__ import annotations

import os
from pathlib import Path


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def _cgroup_available() -> int | None:
    root = Path("/sys/fs/cgroup")
    try:
        limit = (root / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return max(0, int(limit) - int((root / "memory.current").read_text()))
    except (OSError, ValueError):
        return None


def available_memory() -> int:
    """Bytes this process may still allocate: MemAvailable, or less under a cgroup limit."""
    available = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                available = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        pass
    if available is None:
        try:
            available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
        except (AttributeError, ValueError, OSError):
            return 2**62  # unknown: never refuse
    limit = _cgroup_available()
    return available if limit is None else min(available, limit)


def format_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if n < 1024 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def fitting_workers(per_worker: int, workers: int, available: int | None = None) -> int:
    """The most of ``workers`` processes of ``per_worker`` bytes each that fit in memory."""
    available = available_memory() if available is None else available
    return max(1, min(workers, available // max(1, per_worker)))


def cap_workers(workers: int | None, what: str) -> tuple[int, str | None]:
    """``workers`` capped to the usable cores; a one-line note when capped.

    ``None`` means all cores. More workers than cores only add memory and switching: results
    do not depend on the number of workers.
    """
    cores = usable_cores()
    if workers is None:
        return cores, None
    if workers <= cores:
        return workers, None
    return cores, (
        f"{what} {workers} capped to {cores}, the usable cores of this machine "
        "(more would not help; results do not depend on it)"
    )
