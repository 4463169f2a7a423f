"""The installed versions of the packages a run records."""

from __future__ import annotations

import functools
import shutil
import subprocess
from collections.abc import Iterable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def installed_versions(names: Iterable[str]) -> dict[str, str]:
    """The installed version of each package of ``names`` ("unknown" where it is not)."""
    versions = {}
    for name in names:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "unknown"
    return versions


@functools.cache
def source_commit() -> dict[str, str | bool] | None:
    """``{"commit": ..., "modified": ...}`` of the git checkout the package runs from (its
    HEAD, and whether tracked files differ from it); None where there is none (an installed
    wheel, no git): config.json then records nothing, and its bytes are as before."""
    root = Path(__file__).resolve().parents[3]  # src/omopso_rl/core/ -> the checkout
    if not (root / ".git").exists() or shutil.which("git") is None:
        return None
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    if len(head) != 40:
        return None
    return {"commit": head, "modified": bool(status.strip())}
