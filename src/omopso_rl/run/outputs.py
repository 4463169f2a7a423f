"""Output paths: checked before any work starts, replaced by ``--force`` only when they are ours.

Every command that writes something checks its output path first (:func:`check_output`), so
that a mistake costs one line on stderr, not a finished search:

- the path must be non-empty, and every existing part of it above the output a folder that
  this process can write in;
- an output that exists is refused unless ``--force`` is given, and ``--force`` replaces it
  only when it is recognisably one of the command's own outputs (:data:`KINDS`): a run folder
  by its files, a report folder by its ``index.html`` and ``summary.json``, a video folder by
  its ``index.json`` and the videos it lists, a CSV or JSON file
  by the content the command writes. Anything else (a folder of other files, a plain file where
  a folder is expected) is refused, with or without ``--force``;
- an empty folder is used as it is.

A folder written whole (a run folder, a report) is built under a temporary name beside its
destination (:func:`building`) and moved into place once complete: an interruption or a full
disk leaves the destination as it was (absent, or the old complete folder).

Writing errors (a full disk, a folder made read-only or removed meanwhile) become one-line
:class:`~omopso_rl.core.errors.UserError` s through :func:`writing`.
"""

from __future__ import annotations

import contextlib
import csv
import glob
import json
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import UserError

PARTIAL_MARK = ".partial-"  # in the name of a folder being built beside its destination
REPLACED_MARK = ".replaced"  # a destination's old content while the new one is moved in
# What a report writes at its top level (a folder holding only these is a report's leftover).
REPORT_ENTRIES = frozenset(
    {
        "reference_fronts",
        "indicators.csv",
        "final_indicators.csv",
        "sample_efficiency.csv",
        "sample_efficiency.md",
        "table.md",
        "ranks.md",
        "table.tex",
        "table.csv",
        "figures",
        "videos",
        "plotly.min.js",
        "summary.json",
        "index.html",
    }
)


# What a run folder holds (docs/run-folder.md): always, and maybe (``--force`` recognises a
# run folder by them).
RUN_FILES = (
    "config.json",
    "front.csv",
    "policies.npz",
    "history.csv",
    "history_fronts.csv",
)
OPTIONAL_FILES = ("front.png", "held_out.csv", "held_out_discounted.csv", "diagnostics.csv")


def _run_folder(path: Path) -> bool:
    names = {p.name for p in path.iterdir()}
    return "config.json" in names and names <= set(RUN_FILES) | set(OPTIONAL_FILES)


def _report_folder(path: Path) -> bool:
    """A complete report, or what an interrupted one wrote in place (before reports were
    built beside their folder): nothing but the report's own file and folder names."""
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        summary = None
    if (path / "index.html").is_file() and isinstance(summary, dict) and "n_runs" in summary:
        return True
    return {p.name for p in path.iterdir()} <= REPORT_ENTRIES


def _evaluate_csv(path: Path) -> bool:
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            header = next(csv.reader(handle), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return False
    return bool(header) and header[0] == "policy"


def _stats_json(path: Path) -> bool:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and {"algorithms", "environments", "alpha"} <= set(data)


def _comparison_folder(path: Path) -> bool:
    names = {p.name for p in path.iterdir()}
    return "comparison.json" in names and names <= {
        "comparison.csv",
        "comparison.json",
        "comparison.md",
    }


def _video_folder(path: Path) -> bool:
    try:
        index = json.loads((path / "index.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    if not isinstance(index, dict) or not isinstance(index.get("videos"), list):
        return False
    files = {"index.json"} | {v.get("file") for v in index["videos"] if isinstance(v, dict)}
    return {p.name for p in path.iterdir()} <= files


@dataclass(frozen=True)
class OutputKind:
    """What a command writes: a folder or a file, and how to recognise one it wrote."""

    name: str  # e.g. "run folder"
    folder: bool
    recognise: Callable[[Path], bool] | None  # None: --force never applies (e.g. a study)


RUN_FOLDER = OutputKind("run folder", True, _run_folder)
REPORT_FOLDER = OutputKind("report folder", True, _report_folder)
EVALUATION_CSV = OutputKind("evaluation table (CSV)", False, _evaluate_csv)
STATS_JSON = OutputKind("statistics file (JSON)", False, _stats_json)
STUDY_FOLDER = OutputKind("study folder", True, None)
SENSITIVITY_FOLDER = OutputKind("sensitivity folder", True, None)
VIDEO_FOLDER = OutputKind("video folder", True, _video_folder)
COMPARISON_FOLDER = OutputKind("comparison folder", True, _comparison_folder)
KINDS = (
    RUN_FOLDER,
    REPORT_FOLDER,
    EVALUATION_CSV,
    STATS_JSON,
    STUDY_FOLDER,
    SENSITIVITY_FOLDER,
    VIDEO_FOLDER,
    COMPARISON_FOLDER,
)


def _probe(folder: Path) -> None:
    """Raise a UserError unless this process can create entries in the existing ``folder``."""
    try:
        probe = tempfile.mkdtemp(prefix=".omopso-rl-probe-", dir=folder)
    except OSError as error:
        raise UserError(f"cannot write in {folder}: {error.strerror or error}") from None
    os.rmdir(probe)


# The most characters that a command adds to an output's name for the files it writes beside
# it: ``.<name>.partial-XXXXXXXX`` (tempfile's 8), ``.<name>.replaced``, ``.<name>.lock``.
NAME_OVERHEAD = max(1 + len(PARTIAL_MARK) + 8, 1 + len(REPLACED_MARK), 1 + len(".lock"), 2 + 8)


def check_name_length(path: Path, folder: Path, option: str = "--out") -> None:
    """Raise a one-line UserError, before any work, if a file beside ``path`` named after it
    (a temporary folder, a lock) would be longer than ``folder``'s file system allows."""
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    longest = len(os.fsencode(path.name))
    if longest + NAME_OVERHEAD > limit:
        raise UserError(
            f"{option} {path}: its name is {longest} bytes long; at most "
            f"{limit - NAME_OVERHEAD} fit here ({limit}, less the {NAME_OVERHEAD} that "
            "omopso-rl adds for its temporary files)"
        )


def check_output(path: str | Path, kind: OutputKind, force: bool = False, option="--out") -> Path:
    """``path`` as a Path if ``kind`` may be written there (see the module docstring)."""
    if str(path).strip() == "":
        raise UserError(f"{option} is empty; give a path")
    path = Path(path)
    if "\0" in str(path):
        raise UserError(f"{option} {str(path)!r} is not a valid path")
    try:
        exists = path.exists() or path.is_symlink()
    except OSError as error:  # e.g. a name too long for the file system
        raise UserError(f"{option} {path}: {error.strerror or error}") from None
    if not exists:
        ancestor = path.parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise UserError(f"cannot create {path}: {ancestor} is a file, not a folder")
        _probe(ancestor)
        check_name_length(path, ancestor, option)
        return path
    check_name_length(path, path.parent, option)
    if kind.folder and not path.is_dir():
        raise UserError(f"{path} exists and is not a folder; choose another {option}")
    if not kind.folder and path.is_dir():
        raise UserError(f"{path} is a folder; {option} names a file")
    if kind.folder:
        _probe(path)
        if not any(path.iterdir()):
            return path
    else:
        _probe(path.parent)
    if kind.recognise is None:  # the command checks such a folder itself (e.g. a study's)
        return path
    ours = kind.recognise(path)
    if not force:
        hint = "pass --force to replace it" if ours else f"--force replaces only a {kind.name}"
        raise UserError(f"{path} already exists; choose another {option} or {hint}")
    if not ours:
        raise UserError(
            f"{path} is not a {kind.name}; --force replaces only a {kind.name}, "
            f"choose another {option}"
        )
    return path


@contextlib.contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Turn an error while writing ``path`` (disk full, permission, folder gone) into one line."""
    try:
        yield
    except UserError:
        raise
    except OSError as error:
        reason = error.strerror or str(error)
        where = (
            f" ({error.filename})" if error.filename and str(error.filename) != str(path) else ""
        )
        raise UserError(f"cannot write {path}: {reason}{where}") from None


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it (removed on failure)."""
    path = Path(path)
    with writing(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        try:
            with os.fdopen(handle, "w", encoding="utf-8", newline="") as stream:
                stream.write(text)
            os.replace(temporary, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
            raise
    return path


def _leftovers(path: Path) -> list[Path]:
    name = glob.escape(path.name)
    return sorted(path.parent.glob(f".{name}{PARTIAL_MARK}*")) + sorted(
        path.parent.glob(f".{name}{REPLACED_MARK}")
    )


def remove_leftovers(path: str | Path) -> list[Path]:
    """Clear what an interrupted :func:`building` of ``path`` left beside it; return it.

    The caller holds ``path``'s lock (no other process is building it). A half-built
    temporary folder is removed; an old folder moved aside (``.<name>.replaced``) is moved
    back if ``path`` itself is missing (the process ended between the two renames), else
    removed.
    """
    path = Path(path)
    found = _leftovers(path) if path.parent.is_dir() else []
    for leftover in found:
        if leftover.name.endswith(REPLACED_MARK) and not (path.exists() or path.is_symlink()):
            leftover.rename(path)
        else:
            shutil.rmtree(leftover, ignore_errors=True)
    return found


def move_into_place(partial: Path, path: Path) -> None:
    """Put the complete folder ``partial`` at ``path``, replacing what is there.

    The old folder is renamed aside first and removed once the new one is in place, so that
    ``path`` never holds a mixture of the two.
    """
    if not (path.exists() or path.is_symlink()):
        partial.rename(path)
        return
    old = path.with_name(f".{path.name}{REPLACED_MARK}")
    shutil.rmtree(old, ignore_errors=True)
    with _uninterrupted():
        path.rename(old)
        try:
            partial.rename(path)
        except BaseException:
            old.rename(path)
            raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def _uninterrupted() -> Iterator[None]:
    """Hold back SIGINT and SIGTERM for a moment (two renames), so that Ctrl-C never leaves a
    destination moved aside and its replacement not yet in place."""
    blocked = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def building(path: str | Path) -> Iterator[Path]:
    """Yield a new temporary folder beside ``path``; once the block ends normally it replaces
    ``path`` (:func:`move_into_place`); if the block raises (an error, Ctrl-C), it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{path.name}{PARTIAL_MARK}", dir=path.parent))
    try:
        yield partial
        move_into_place(partial, path)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
