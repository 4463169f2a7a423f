"""One process at a time on a folder: an ``flock`` on a lock file holding its holder's PID.

``flock`` is atomic and released by the kernel when its process ends, however it ends, so a
second process is refused with one line naming the first, and a lock file left by a process
that is gone is simply taken over. A study or a sensitivity analysis locks ``<out>/.lock``
(:class:`FolderLock`); a report, whose folder is replaced whole, locks ``.<name>.lock`` beside
it (:func:`sibling_lock`).
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path

from ..core.errors import UserError
from ..run.outputs import writing

LOCK_FILE = ".lock"


class FolderLock:
    """An exclusive lock on a folder: ``with FolderLock(out): ...``.

    The lock is an ``flock`` on ``out/<name>`` (default ``.lock``), which holds the PID, host
    and start time of its holder. A second process is refused with a one-line UserError naming
    the holder and ``subject`` (default ``out``); a lock file whose process is gone holds no
    ``flock`` and is taken over (``previous`` then holds what it said). The folder is created
    if needed, and removed again on release if this lock created it and it is still empty.
    """

    def __init__(
        self,
        out: str | Path,
        kind: str = "study",
        name: str = LOCK_FILE,
        subject: str | Path | None = None,
    ) -> None:
        self.out = Path(out)
        self.kind = kind
        self.path = self.out / name
        self.subject = Path(subject) if subject is not None else self.out
        self.previous: dict | None = None
        self._fd: int | None = None
        self._created = False

    @staticmethod
    def holder(path: Path) -> dict | None:
        """What the lock file at ``path`` says of its holder (None if nothing readable)."""
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def acquire(self) -> FolderLock:
        with writing(self.out):
            self._created = not self.out.exists()
            self.out.mkdir(parents=True, exist_ok=True)
            while True:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    os.close(fd)
                    raise UserError(self._busy()) from None
                # the file may have been removed (released) between open and flock: retry
                try:
                    same = os.path.samestat(os.fstat(fd), os.stat(self.path))
                except FileNotFoundError:
                    same = False
                if same:
                    break
                os.close(fd)
            self.previous = self.holder(self.path)
            info = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
            self._fd = fd
        return self

    def _busy(self) -> str:
        holder = self.holder(self.path) or {}
        who = (
            f"PID {holder.get('pid')} on host {holder.get('host')}, since {holder.get('started')}"
            if holder
            else "a process that is still starting"
        )
        return (
            f"{self.subject} is in use by another omopso-rl process ({who}); wait for it to "
            f"end, or stop it, before starting this {self.kind} again"
        )

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # while still holding it: see acquire's retry
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None
        if self._created:
            try:
                self.out.rmdir()  # only if still empty: nothing was started
            except OSError:
                pass

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def sibling_lock(path: str | Path, kind: str) -> FolderLock:
    """A lock on ``path`` taken beside it (``.<name>.lock``): for a folder replaced whole."""
    path = Path(path)
    return FolderLock(path.parent, kind=kind, name=f".{path.name}.lock", subject=path)
