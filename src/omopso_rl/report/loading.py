"""Loading a study's run folders for the report: one ``RunResult`` per readable run."""

from __future__ import annotations

import os
import re
import shlex
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.testproblems import maximised
from ..jobs.identity import UnknownFormat, stored_identity
from ..run.folder import broken_links, find_runs, load_run, settings_conflict

Warn = Callable[[str], None]


def warn_stderr(message: str) -> None:
    """The default ``warn``: one line on stderr."""
    print(f"omopso-rl: warning: {message}", file=sys.stderr)


@dataclass
class RunResult:
    """What the report needs of one run folder."""

    env: str
    algorithm: str
    trial: str
    path: Path
    objective_names: list[str]
    generations: np.ndarray  # sorted generation numbers with a recorded front
    fronts: list[np.ndarray]  # the front after each generation (reward units; test problems:
    # negated objectives, so that higher is better everywhere)
    evaluations: np.ndarray  # cumulative evaluations at each of those generations (NaN: unknown)
    episodes: int | None = None  # training episodes per evaluation
    held_out: np.ndarray | None = None  # held-out returns of the final set (rows of front.csv)
    held_out_episodes: int | None = None
    steps: np.ndarray | None = None  # cumulative environment steps at those generations
    trial_seed: int | None = None  # a paired study's trial seed (config.json's "paired")
    wall_time: np.ndarray | None = None  # seconds since the run started, at those generations
    deterministic: bool = False  # a test problem: its held-out returns are its final front
    # the γ-discounted held-out returns of the same episodes, and their γ (None: none recorded;
    # a test problem's are its held-out returns, for every γ)
    held_out_discounted: np.ndarray | None = None
    held_out_discount: float | None = None
    max_episode_steps: int | None = None  # the run's episode cap (None: the registered one)

    @property
    def final_front(self) -> np.ndarray:
        """The final front on training returns."""
        return self.fronts[-1]


def trial_label(config: dict) -> str:
    """The study's trial number, or ``seed<k>`` for a run made outside a study."""
    trial = config.get("trial")
    return str(trial) if trial is not None else f"seed{config.get('seed')}"


def trial_key(label: str) -> tuple:
    """Sort key: numbered trials in numeric order, then the others by name."""
    return (0, int(label), "") if label.isdigit() else (1, 0, label)


def safe_name(text: str) -> str:
    """``text`` as a file name (runs of other characters become ``_``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text)


def _run_result(record) -> RunResult:
    """Convert a loaded RunRecord; the final front stands for the last generation if missing."""
    history = record.history
    fronts = dict(record.history_fronts)
    if len(history.get("generation", [])):
        last = int(np.max(history["generation"]))
        if last not in fronts or not len(fronts[last]):
            fronts[last] = record.front
    if not fronts:
        fronts[0] = record.front
    generations = np.array(sorted(fronts), dtype=int)

    def column(name: str) -> np.ndarray:
        if name not in history or "generation" not in history:
            return np.full(len(generations), np.nan)
        generation = np.asarray(history["generation"], dtype=int)
        known = dict(zip(generation, history[name], strict=True))
        return np.array([known.get(int(g), np.nan) for g in generations], dtype=float)

    evaluations = column("evaluations")
    held_out = record.config.get("held_out") or {}
    held_out_returns = record.held_out
    discounted = record.held_out_discounted
    if not record.has_episodes and held_out_returns is None:  # no episodes: nothing to draw again
        held_out_returns = maximised(record.front, record.config)
        discounted = held_out_returns
    return RunResult(
        env=record.config["env_id"],
        algorithm=record.config["algorithm"],
        trial=trial_label(record.config),
        path=Path(record.path),
        objective_names=list(record.objective_names),
        generations=generations,
        fronts=[maximised(fronts[g], record.config) for g in generations],
        evaluations=evaluations,
        episodes=record.config.get("episodes"),
        held_out=held_out_returns,
        held_out_episodes=held_out.get("episodes") if record.held_out is not None else None,
        steps=column("steps"),
        trial_seed=(record.config.get("paired") or {}).get("trial_seed"),
        wall_time=column("wall_time_s"),
        deterministic=not record.has_episodes,
        held_out_discounted=discounted,
        held_out_discount=held_out.get("discount") if discounted is not None else None,
        max_episode_steps=record.config.get("max_episode_steps"),
    )


def load_results(
    results_dir: str | Path, warn: Warn = warn_stderr, trials: int | None = None
) -> tuple[list, list]:
    """Every readable run under ``results_dir`` (with ``trials``, only those of trials
    ``0 .. trials-1``) and the skipped ones as (path, reason) pairs."""
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        raise UserError(f"{results_dir}: no such directory")
    paths = find_runs(results_dir)
    if not paths:
        raise UserError(f"no run folders under {results_dir}")
    runs: list[RunResult] = []
    skipped: list[tuple[str, str]] = []
    seen: dict[tuple[str, str, str], Path] = {}
    names: dict[str, list[str]] = {}

    def skip(path: Path, reason: str) -> None:
        warn(f"skipping {path}: {reason}")
        skipped.append((str(path), reason))

    for link in broken_links(results_dir):
        skip(link, f"a symbolic link to {os.readlink(link)}, which does not exist")
    records = []
    for path in paths:
        try:
            records.append(load_run(path))
        except UserError as error:
            skip(path, str(error))
    check_one_study(results_dir, records)
    if trials is not None:
        records = [r for r in records if r.trial is None or r.trial < trials]
    for record in records:
        assert record.path is not None  # a loaded run knows its folder
        path = Path(record.path)
        run = _run_result(record)
        key = (run.env, run.algorithm, run.trial)
        if key in seen:
            skip(path, f"same env, algorithm and trial as {seen[key]}")
            continue
        expected = names.setdefault(run.env, run.objective_names)
        if len(expected) != len(run.objective_names):
            skip(path, f"{len(run.objective_names)} objectives where {run.env} has {len(expected)}")
            continue
        seen[key] = path
        runs.append(run)
    if not runs:
        raise UserError(f"no readable run folders under {results_dir} ({len(skipped)} skipped)")
    # a study's algorithms in its own order (its study.json's), others by name
    order = {a: i for i, a in enumerate(study_order(results_dir) or ())}
    runs.sort(
        key=lambda r: (r.env, order.get(r.algorithm, len(order)), r.algorithm, trial_key(r.trial))
    )
    return runs, skipped


def check_one_study(results_dir: Path, records: list) -> None:
    """Refuse, in one line, runs (or study folders) under ``results_dir`` whose settings differ:
    their indicators would be merged into cells of different budgets."""

    identities = []
    for marker in sorted(results_dir.rglob("study.json")):
        try:
            identity = stored_identity(marker.parent, marker.name)
        except UnknownFormat:
            raise  # a study's file, of a format that this version cannot vouch for
        except UserError:
            continue  # not a study's identity file
        if identity is None:
            continue
        identities.append((marker, identity))
    for marker, identity in identities[1:]:
        first_marker, first = identities[0]
        for key in sorted(set(identity) | set(first)):
            if identity.get(key) != first.get(key):
                raise UserError(
                    f"{results_dir} holds studies with different settings ({key}: "
                    f"{first.get(key)!r} in {first_marker}, {identity.get(key)!r} in {marker}); "
                    "report each study folder on its own"
                )
    conflict = settings_conflict([(r.path, r.config) for r in records])
    if conflict:
        raise UserError(
            f"the runs under {results_dir} differ in {conflict}; report runs of one setting "
            "together (each study folder on its own)"
        )


def require_held_out(runs: list[RunResult], results_dir: str | Path) -> int | None:
    """The held-out episodes of every run; a one-line UserError saying how to add missing ones.

    Runs of a test problem need none (their final front stands for their held-out returns);
    None when every run is one.
    """
    missing = [r for r in runs if r.held_out is None]
    drawn = [r for r in runs if not r.deterministic and r.held_out is not None]
    counts = sorted({r.held_out_episodes for r in drawn if r.held_out_episodes is not None})
    if not missing and not counts:
        return None
    episodes = counts[-1] if counts else 10
    command = f"omopso-rl held-out {shlex.quote(str(results_dir))} --held-out-episodes {episodes}"
    if missing:
        raise UserError(
            f"{len(missing)} of {len(runs)} runs under {results_dir} have no held-out returns "
            f"(held_out.csv); add them with `{command}`, or report the training returns with "
            "--returns training"
        )
    if len(counts) > 1:
        raise UserError(
            f"the runs under {results_dir} hold held-out returns over different numbers of "
            f"episodes ({', '.join(map(str, counts))}); make them equal with `{command} --force`, "
            "or report the training returns with --returns training"
        )
    return episodes


def is_paired(runs: list[RunResult]) -> bool:
    """Whether ``runs`` come from a paired study: every run has a trial seed, and the runs of
    one environment and trial share theirs."""
    seeds: dict[tuple[str, str], int] = {}
    for run in runs:
        if run.trial_seed is None:
            return False
        if seeds.setdefault((run.env, run.trial), run.trial_seed) != run.trial_seed:
            return False
    return bool(runs)


def choose_test(runs: list[RunResult], test: str | None) -> tuple[bool, str]:
    """(paired, test): the signed-rank test by default for a paired study, the rank-sum test
    otherwise; the signed-rank test on unpaired runs is a one-line UserError."""
    paired = is_paired(runs)
    if test is None:
        return paired, "signed-rank" if paired else "rank-sum"
    if test == "signed-rank" and not paired:
        raise UserError(
            "--test signed-rank needs a paired study (paired = true): these runs do not share "
            "their trials' seeds; use --test rank-sum"
        )
    return paired, test


@dataclass(frozen=True)
class StudyRuns:
    """What the report reads of a results folder: its runs, and how to test them."""

    results_dir: str | Path
    runs: list[RunResult]  # every readable run, in (env, algorithm, trial) order
    skipped: list[tuple[str, str]]  # (path, reason) of each run folder left out
    paired: bool  # a paired study (:func:`is_paired`)
    test: str  # the test of Table 1's arrows (:func:`choose_test`)
    held_out_episodes: int | None  # with held-out returns (:func:`require_held_out`)
    order: list[str] | None = None  # the study's own algorithm order (its study.json)


def discounted_runs(runs: list[RunResult], results_dir: str | Path, gamma: float) -> list:
    """``runs`` with their γ-discounted held-out returns standing for their held-out returns;
    a one-line UserError saying how to add them where a run has none at ``gamma``."""
    missing = [
        r
        for r in runs
        if r.held_out_discounted is None or not (r.deterministic or r.held_out_discount == gamma)
    ]
    if missing:
        episodes = missing[0].held_out_episodes or 10
        command = (
            f"omopso-rl held-out {shlex.quote(str(results_dir))} --held-out-episodes {episodes} "
            f"--gamma {gamma:g}"
        )
        raise UserError(
            f"{len(missing)} of {len(runs)} runs under {results_dir} have no held-out returns "
            f"discounted with gamma {gamma:g} (held_out_discounted.csv); add them with "
            f"`{command}` (the same episodes, evaluated once more)"
        )
    return [replace(r, held_out=r.held_out_discounted) for r in runs]


def load_study(
    results_dir: str | Path,
    returns: str,
    test: str | None,
    warn: Warn = warn_stderr,
    trials: int | None = None,
    gamma: float = 1.0,
) -> StudyRuns:
    """The runs under ``results_dir`` (of the first ``trials`` trials, if given) for a report
    on ``returns`` with ``test`` (None: the study's default); one-line UserErrors as
    :func:`load_results`, :func:`choose_test` and, with held-out returns,
    :func:`require_held_out` give them. ``gamma`` below 1: the held-out returns are the
    discounted ones (:func:`discounted_runs`)."""
    runs, skipped = load_results(results_dir, warn, trials)
    paired, test = choose_test(runs, test)
    held_out_episodes = require_held_out(runs, results_dir) if returns == "held-out" else None
    if gamma != 1.0:
        runs = discounted_runs(runs, results_dir, gamma)
    order = study_order(Path(results_dir))
    return StudyRuns(results_dir, runs, skipped, paired, test, held_out_episodes, order)


def study_order(results_dir: Path) -> list[str] | None:
    """The algorithms of the study at ``results_dir`` in its own order (its study.json's),
    or None where there is no readable one."""
    try:
        identity = stored_identity(results_dir, "study.json")
    except UnknownFormat:
        raise
    except UserError:
        return None
    algorithms = identity.get("algorithms") if isinstance(identity, dict) else None
    if isinstance(algorithms, list) and all(isinstance(a, str) for a in algorithms):
        return list(algorithms)
    return None
