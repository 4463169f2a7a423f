"""Writing and reading run folders (format: docs/run-folder.md).

A folder is written whole or not at all: it is built under a temporary name beside its
destination and renamed into place once every file is written. Each file's format, writer
and checked reader is in :mod:`.folder_files`; this module puts them together into a folder.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.policies import OPTIONAL_FIELDS, PolicySpec
from ..core.run_settings import ENVIRONMENT_SETTINGS
from ..core.testproblems import DECISION_VECTOR
from ..evaluation import DEFAULT_ENGINE, EvaluationSettings
from .config import RunConfig, read_config
from .diagnostics import DIAGNOSTICS, DIAGNOSTICS_FILE, diagnostics_rows
from .folder_files import (
    DISCOUNTED_FILE,
    HELD_OUT_FILE,
    HISTORY_COLUMNS,
    check_header,
    check_integers,
    check_weights,
    config_file_text,
    format_values,
    history_row,
    is_npz,
    read_csv,
    read_held_out,
    read_text,
    strict_constant,
    write_csv,
    write_held_out_csv,
)
from .folder_files import LiveHistory as LiveHistory  # read from here too
from .outputs import (  # what a run folder holds is declared with the other folders' kinds
    PARTIAL_MARK,
    RUN_FILES,
    RUN_FOLDER,
    check_output,
    move_into_place,
    writing,
)


@dataclass
class RunRecord:
    """A run as it lies on disk (or as it is about to be written)."""

    config: dict
    objective_names: list[str]
    front: np.ndarray  # (k, m) reward units
    weights: np.ndarray  # (k, n_var)
    policy: PolicySpec | None  # None: decision vectors of a test problem
    history: dict[str, np.ndarray]  # columns of history.csv
    history_fronts: dict[int, np.ndarray] = field(default_factory=dict)  # generation -> (k_g, m)
    path: Path | None = None
    held_out: np.ndarray | None = None  # (k, m) held-out mean returns, rows as in front
    # (k, m) their γ-discounted mean returns (γ: config.json's held_out.discount)
    held_out_discounted: np.ndarray | None = None
    # the columns of diagnostics.csv (omopso_rl.run.diagnostics), written when present; a
    # loaded record leaves them out
    diagnostics: dict[str, list[float]] | None = None

    @property
    def env_id(self) -> str:
        return self.config["env_id"]

    @property
    def algorithm(self) -> str:
        return self.config["algorithm"]

    @property
    def trial(self) -> int | None:
        return self.config.get("trial")

    @property
    def has_episodes(self) -> bool:
        """Whether its front holds returns of policies on episodes (not a test problem's
        minimised objectives of decision vectors)."""
        return self.config.get("objective_sense") != "minimise"

    def evaluation_settings(
        self,
        episodes: int,
        engine: str | None = None,
        workers: int = 1,
        max_episode_steps: int | None = None,
    ) -> EvaluationSettings:
        """Settings that evaluate this run's policies as the run did (its episode cap, its
        discount and its policy architecture, whatever algorithm trained them) on ``engine``
        (default: the default engine)."""
        assert self.policy is not None, "a test problem's run has no policies to evaluate"
        return RunConfig.of(self.config).evaluation_settings(
            episodes=episodes,
            engine=engine or DEFAULT_ENGINE,
            workers=workers,
            max_episode_steps=max_episode_steps,
            policy=self.policy,
        )


def place_held_out(config: dict, info: dict) -> dict:
    """``config`` with its ``held_out`` entry set to ``info``, always at the same place.

    The entry goes just before ``study`` (which a study adds once the run is back), or last:
    a run folder gets the same config.json whether a run or ``omopso-rl held-out`` wrote it.
    """
    rest = {k: v for k, v in config.items() if k != "held_out"}
    placed: dict = {}
    for key, value in rest.items():
        if key == "study":
            placed["held_out"] = info
        placed[key] = value
    placed.setdefault("held_out", info)
    return placed


def _replace_file(path: Path, write) -> None:
    """Write ``path`` atomically: ``write(handle)`` into a temporary file, then rename it."""
    temporary = path.with_name(f".{path.name}{PARTIAL_MARK}{os.getpid()}")
    try:
        with open(temporary, "w", newline="") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def update_held_out(
    path: str | Path,
    record: RunRecord,
    returns: np.ndarray,
    info: dict,
    discounted: np.ndarray | None = None,
) -> None:
    """Give the existing run folder ``path`` (read as ``record``) held-out returns (and their
    discounted ones, where ``info`` has a ``discount``).

    Each file is replaced atomically, in an order that never leaves config.json describing
    held-out returns that ``held_out.csv`` (``held_out_discounted.csv``) does not hold: an
    older entry is taken out first, the files written next, and the new entry put in last.
    """
    path = Path(path)
    returns = np.asarray(returns, dtype=np.float64)
    for values in (returns, returns if discounted is None else discounted):
        if np.shape(values) != record.front.shape:
            raise ValueError(
                f"held-out returns {np.shape(values)} do not match front {record.front.shape}"
            )
    if discounted is None:  # no discounted returns: the entry claims none (a file is a leftover)
        info = {k: v for k, v in info.items() if k != "discount"}
    elif "discount" not in info:
        raise ValueError("discounted held-out returns go with a discount in their entry")
    config = record.config
    if "held_out" in config:
        config = {k: v for k, v in config.items() if k != "held_out"}
        _replace_file(path / "config.json", lambda s: s.write(config_file_text(config)))
    names = list(record.objective_names)
    _replace_file(path / HELD_OUT_FILE, lambda s: write_held_out_csv(s, names, returns))
    if discounted is not None:
        values = np.asarray(discounted, dtype=np.float64)
        _replace_file(path / DISCOUNTED_FILE, lambda s: write_held_out_csv(s, names, values))
    config = place_held_out(config, info)
    _replace_file(path / "config.json", lambda s: s.write(config_file_text(config)))
    record.config, record.held_out = config, returns
    record.held_out_discounted = None if discounted is None else np.asarray(discounted, float)


def _save_policies(path: Path, record: RunRecord, spec: PolicySpec) -> None:
    np.savez(
        path,
        weights=np.asarray(record.weights, dtype=np.float64),
        objectives=np.asarray(record.front, dtype=np.float64),
        obs_dim=spec.obs_dim,
        action_type=spec.action_type,
        action_dim=spec.action_dim,
        hidden=np.asarray(spec.hidden, dtype=np.int64),
        activation=spec.activation,
        action_low=np.asarray(spec.action_low, dtype=np.float64),
        action_high=np.asarray(spec.action_high, dtype=np.float64),
        env_id=record.config["env_id"],
        **spec_options(spec),
    )


# What draws a figure of a run into its folder as the folder is written: (record, folder).
RunFigure = Callable[[RunRecord, Path], None]


def write_run(
    path: str | Path, record: RunRecord, force: bool = False, figure: RunFigure | None = None
) -> Path:
    """Write ``record`` as a run folder at ``path``, atomically; ``figure`` (the front's, from
    :func:`omopso_rl.run.runner.draw_front`) draws into the folder before it is moved in place.

    An existing folder is refused unless ``force``, and even then unless it is a run folder
    (:func:`omopso_rl.run.outputs.check_output`); it is replaced only once the new folder is
    complete. A failure to write (disk full, no permission) is a one-line UserError and leaves
    nothing behind.
    """
    path = check_output(path, RUN_FOLDER, force)
    config = record.config
    entry = config.get("held_out")
    if isinstance(entry, dict) and "discount" in entry and record.held_out_discounted is None:
        # no discounted returns to write: the entry claims none
        config = place_held_out(config, {k: v for k, v in entry.items() if k != "discount"})
    with writing(path):
        config_text = config_file_text(config)
        return _write_folder(path, lambda partial: _fill_run(partial, record, config_text, figure))


def _write_folder(path: Path, fill: Callable[[Path], None]) -> Path:
    """The one atomic folder writer: ``fill`` writes the files into a new partial folder beside
    ``path``, which is synced and moved into place whole; on any error nothing is left."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{path.name}{PARTIAL_MARK}", dir=path.parent))
    try:
        fill(partial)
        for child in partial.iterdir():
            with open(child, "rb") as handle:
                os.fsync(handle.fileno())
        move_into_place(partial, path)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return path


def _fill_run(partial: Path, record: RunRecord, config_text: str, figure: RunFigure | None) -> None:
    names = list(record.objective_names)
    (partial / "config.json").write_text(config_text)
    write_csv(partial / "front.csv", names, (format_values(r) for r in record.front))
    if record.held_out is not None:
        with open(partial / HELD_OUT_FILE, "w", newline="") as handle:
            write_held_out_csv(handle, names, record.held_out)
    if record.held_out_discounted is not None:
        with open(partial / DISCOUNTED_FILE, "w", newline="") as handle:
            write_held_out_csv(handle, names, record.held_out_discounted)
    spec = record.policy
    if spec is None:  # a test problem's decision vectors (omopso_rl.core.testproblems)
        np.savez(
            partial / "policies.npz",
            weights=np.asarray(record.weights, dtype=np.float64),
            objectives=np.asarray(record.front, dtype=np.float64),
            kind=DECISION_VECTOR,
            env_id=record.config["env_id"],
        )
    else:
        _save_policies(partial / "policies.npz", record, spec)
    columns = [record.history[c] for c in HISTORY_COLUMNS]
    write_csv(
        partial / "history.csv",
        list(HISTORY_COLUMNS),
        (history_row(row) for row in zip(*columns, strict=True)),
    )
    write_csv(
        partial / "history_fronts.csv",
        ["generation", *names],
        (
            [int(g), *format_values(row)]
            for g, front in record.history_fronts.items()
            for row in front
        ),
    )
    if record.diagnostics is not None:
        write_csv(
            partial / DIAGNOSTICS_FILE,
            ["generation", *DIAGNOSTICS],
            diagnostics_rows(record.diagnostics),
        )
    if figure is not None:
        figure(record, partial)


def copy_run(source: str | Path, path: str | Path, config: dict) -> Path:
    """Copy the run folder ``source`` to ``path`` (which must not exist yet), atomically, with
    ``config`` as its config.json; every other file is copied byte for byte."""
    source, path = Path(source), Path(path)
    config_text = config_file_text(config)

    def fill(partial: Path) -> None:
        for child in sorted(source.iterdir()):
            if child.is_file() and child.name != "config.json":
                shutil.copyfile(child, partial / child.name)
        (partial / "config.json").write_text(config_text)

    with writing(path):
        return _write_folder(path, fill)


def spec_options(spec: PolicySpec) -> dict:
    """The optional policy fields that differ from the paper's policy (none for it)."""
    return {key: value for key, value in spec.to_dict().items() if key in OPTIONAL_FIELDS}


def load_run(path: str | Path) -> RunRecord:
    """Read and check a run folder; a missing or corrupt one raises a one-line UserError."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path} is not a run folder (no such directory)")
    missing = [name for name in RUN_FILES if not (path / name).is_file()]
    if missing:
        raise UserError(f"{path} is not a complete run folder (missing {', '.join(missing)})")
    reading = "config.json"  # the file being read, named by every message about it
    try:
        config = json.loads(read_text(path / "config.json"), parse_constant=strict_constant)
        if not isinstance(config, dict):
            raise ValueError(f"holds a JSON {type(config).__name__}, not an object")
        reading = "front.csv"
        names, front = read_csv(path / "front.csv")
        if isinstance(config.get("objective_names"), list):
            check_header("front.csv", names, [str(n) for n in config["objective_names"]])
        reading = "policies.npz"
        if not is_npz(path / "policies.npz"):
            raise ValueError("is not an .npz archive (numpy's savez format)")
        with np.load(path / "policies.npz", allow_pickle=False) as npz:
            weights = npz["weights"]
            check_weights(weights)
            if "kind" in npz.files and str(npz["kind"]) == DECISION_VECTOR:
                policy = None
            else:
                policy = PolicySpec.from_dict(
                    {k: npz[k].tolist() for k in npz.files if k != "weights"}
                )
            policies_env = str(npz["env_id"]) if "env_id" in npz.files else None
        reading = "history.csv"
        header, table = read_csv(path / "history.csv")
        check_header("history.csv", header, list(HISTORY_COLUMNS))
        check_integers(table[:, [i for i, n in enumerate(header) if n != "wall_time_s"]])
        history = {
            name: table[:, i] if name == "wall_time_s" else table[:, i].astype(np.int64)
            for i, name in enumerate(header)
        }
        reading = "history_fronts.csv"
        fronts_header, fronts_table = read_csv(path / "history_fronts.csv")
        check_header("history_fronts.csv", fronts_header, ["generation", *names])
        check_integers(fronts_table[:, :1])
        generations = fronts_table[:, 0].astype(int)
        history_fronts = {
            int(g): fronts_table[generations == g, 1:] for g in np.unique(generations)
        }
        reading = ""  # the checks across files name the files they compare
        n_var = config.get("n_var") if policy is None else policy.n_weights
        if len(weights) != len(front) or weights.shape[1] != n_var:
            raise ValueError("policies.npz does not match front.csv")
        read_config(config, names, policy, policies_env)
        reading = HELD_OUT_FILE
        held_out = read_held_out(path, config, names, front)
        reading = DISCOUNTED_FILE
        discounted = read_held_out(path, config, names, front, DISCOUNTED_FILE)
    except UserError:
        raise
    except Exception as error:  # any parse failure means a corrupt folder
        message = str(error) or type(error).__name__
        if reading and not message.startswith(reading):
            message = f"{reading}: {message}"
        raise UserError(f"{path} is a corrupt run folder: {message}") from None
    return RunRecord(
        config=config,
        objective_names=names,
        front=front,
        weights=weights,
        policy=policy,
        history=history,
        history_fronts=history_fronts,
        path=path,
        held_out=held_out,
        held_out_discounted=discounted,
    )


def require_policies(record: RunRecord, command: str) -> PolicySpec:
    """The policies' spec of ``record``; a one-line UserError if it is a run on a test problem
    (decision vectors, no policies): ``command`` replays policies in an environment."""
    if record.policy is None:
        raise UserError(
            f"{record.path} is a run on the test problem {record.env_id}: it holds decision "
            f"vectors, not policies, so there is nothing for {command} to replay (its "
            "front.csv holds the exact objectives)"
        )
    return record.policy


# The settings every run of one study shares (a report compares runs only under them).
SHARED_SETTINGS = ("pop_size", "generations", *ENVIRONMENT_SETTINGS)


def settings_conflict(configs: list[tuple[Path, dict]]) -> str | None:
    """A one-line description of the first setting on which runs differ, or None.

    Compared among the runs of each environment (a study may mix test problems, which have no
    episodes or network, with environments): :data:`SHARED_SETTINGS`; among all runs: the
    study's name and seed (``config["study"]``) and per algorithm its ``algorithm_options``. A
    key absent from a config counts as its own value. (Held-out episodes are checked by the
    report where it reads held-out returns.)
    """
    first: dict[tuple, tuple[object, Path]] = {}
    for path, config in configs:
        study = config.get("study")
        if not isinstance(study, dict):
            study = {}
        env = config.get("env_id")
        values = {(key, env): config.get(key) for key in SHARED_SETTINGS}
        values[("study name", None)] = study.get("name")
        values[("study seed", None)] = study.get("seed")
        options = f"{config.get('algorithm')} options"
        values[(options, None)] = config.get("algorithm_options") or {}
        for key, value in values.items():
            if key not in first:
                first[key] = (value, path)
            elif first[key][0] != value:
                seen, where = first[key]
                return f"{key[0]}: {seen!r} in {where}, {value!r} in {path}"
    return None


def is_partial(path: Path) -> bool:
    """Whether ``path`` is a temporary folder of a run that was cut off."""
    return path.name.startswith(".") and PARTIAL_MARK in path.name


def _walk(root: str | Path) -> Iterator[tuple[Path, list[str]]]:
    """Every folder under ``root`` and the names of its other entries, symbolic links to
    folders followed (a link back to a folder above it is not: it would never end), the
    temporary folders of runs being written left out."""
    real: dict[Path, str] = {}
    for directory, subdirectories, files in os.walk(root, followlinks=True):
        folder = Path(directory)
        real[folder] = os.path.realpath(folder)
        above = {real[p] for p in folder.parents if p in real}
        if real[folder] in above or is_partial(folder):
            subdirectories[:] = []
            continue
        subdirectories[:] = sorted(d for d in subdirectories if not is_partial(folder / d))
        yield folder, files


def broken_links(root: str | Path) -> list[Path]:
    """The symbolic links under ``root`` whose target does not exist (a run that a link was
    meant to bring in, and does not), sorted."""
    return sorted(
        folder / name
        for folder, files in _walk(root)
        for name in files
        if (folder / name).is_symlink() and not (folder / name).exists()
    )


def find_runs(root: str | Path) -> list[Path]:
    """Every complete run folder under ``root`` (those holding a config.json), sorted.

    Symbolic links to folders are followed, as a study follows them when it counts its runs
    (but never back to a folder above: :func:`_walk`).
    """
    return sorted(
        folder
        for folder, files in _walk(root)
        if "config.json" in files and (folder / "config.json").is_file()
    )
