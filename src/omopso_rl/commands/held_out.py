"""``omopso-rl held-out``: add held-out returns to existing run folders (no new search)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from ..core.errors import UserError
from ..core.machine import cap_workers
from ..core.memory import check_memory
from ..jobs.identity import amend_identity, stored_identity
from ..jobs.locks import DirectoryLock, FolderLock
from ..run.folder import find_runs, load_run
from ..run.held_out import DEFAULT_EPISODES, DISCOUNT, add_held_out, check_discount
from ..run.outputs import writing
from ..run.runner import RunSpec
from ..study import STUDY_FILE
from .common import add_deprecated_alias, counted, folder_path, positive_int

HELP = "re-evaluate the final set of existing run folders on held-out episodes"
DESCRIPTION = (
    "For every run folder under RESULTS_DIR (a study folder, or one run folder) "
    "that has no held-out returns over --held-out-episodes episodes yet, evaluate the policies of "
    "its front on held-out episodes and write held_out.csv, exactly as a run does after "
    "its search (see docs/run-folder.md), and their gamma-discounted returns in "
    "held_out_discounted.csv; a folder whose held-out returns predate the discounted ones "
    "gets those of the same episodes. Resumable: folders already done are skipped."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "results_dir", type=folder_path, metavar="RESULTS_DIR", help="a study or run folder"
    )
    parser.add_argument(
        "--held-out-episodes",
        type=positive_int,
        default=DEFAULT_EPISODES,
        help=f"held-out episodes per policy, as run's and study's --held-out-episodes "
        f"(default: {DEFAULT_EPISODES})",
    )
    add_deprecated_alias(
        parser, "--episodes", "--held-out-episodes", "held_out_episodes", positive_int
    )
    parser.add_argument(
        "--gamma",
        type=float,
        default=DISCOUNT,
        help="the discount factor of the discounted held-out returns, in (0, 1] "
        f"(default: {DISCOUNT}, the morl-baselines protocol's)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="evaluation threads; results do not depend on it; more than the cores are "
        "capped (default: all cores)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace held-out returns over another number of episodes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    root = Path(args.results_dir)
    check_discount(args.gamma)
    if not root.is_dir():
        raise UserError(f"{root}: no such directory")
    folders = find_runs(root)
    if not folders:
        raise UserError(f"no run folders under {root}")
    workers, note = cap_workers(args.workers, "--workers")
    for folder in folders:  # the memory of the first readable folder's evaluation
        try:
            first = load_run(folder)
        except UserError:
            continue
        if first.policy is None:  # a test problem's run: nothing to evaluate
            continue
        check_memory(
            RunSpec(
                env_id=first.env_id,
                pop_size=max(2, len(first.weights)),
                generations=0,
                episodes=args.held_out_episodes,
                hidden=first.policy.hidden,
                activation=first.policy.activation,
                held_out_episodes=0,
            )
        )
        break
    if note:
        print(f"omopso-rl: note: {note}", file=sys.stderr)
    # A study folder is written by one process at a time (docs/outputs.md), and so is a run
    # folder inside it: the study that holds RESULTS_DIR (or a folder above it) is locked.
    study = enclosing_study(root)
    if study is not None:
        stored_identity(study, STUDY_FILE)  # a study of a format this version reads
    lock = FolderLock(study, kind="held-out evaluation") if study is not None else None
    if lock is not None:
        lock.acquire()
    try:
        code = _add(args, root, folders, workers)
        if study == root and lock is not None and code == 0:
            # every run of the study now holds held-out returns over --held-out-episodes episodes:
            # so does its identity, and runs added later by the study get the same
            amend_identity(
                root, STUDY_FILE, {"held_out_episodes": args.held_out_episodes}, "held-out"
            )
        return code
    finally:
        if lock is not None:
            lock.release()


def enclosing_study(root: Path) -> Path | None:
    """The study folder that is ``root`` or holds it (None: a run folder on its own)."""
    for folder in (root, *root.absolute().parents):
        if (folder / STUDY_FILE).is_file():
            return root if folder == root.absolute() else folder
    return None


def _add(args, root, folders, workers) -> int:
    added = present = not_applicable = 0
    failed: list[str] = []
    bar = tqdm(folders, unit="run", file=sys.stderr, dynamic_ncols=True, disable=args.quiet)
    for folder in bar:
        bar.set_postfix_str(str(folder.relative_to(root)) if folder != root else folder.name)
        try:
            # one held-out evaluation of a run folder at a time, its --force checked under it
            with DirectoryLock(folder, "held-out evaluation"), writing(folder):
                record = load_run(folder)
                if record.policy is None:  # a test problem: held-out returns do not apply
                    not_applicable += 1
                    continue
                done = add_held_out(
                    folder,
                    args.held_out_episodes,
                    workers=workers,
                    force=args.force,
                    record=record,
                    discount=args.gamma,
                )
            if done:
                added += 1
            else:
                present += 1
        except UserError as error:
            failed.append(str(error))
            tqdm.write(f"omopso-rl: error: {error}", file=sys.stderr)
    bar.close()
    tests = (
        f", {not_applicable} on test problems (no episodes: held-out returns do not apply)"
        if not_applicable
        else ""
    )
    print(
        f"held-out returns over {counted(args.held_out_episodes, 'episode')} (and discounted with "
        f"gamma {args.gamma:g}): {added} run(s) added, "
        f"{present} already had them{tests}, {len(failed)} failed"
    )
    if failed:
        print(
            f"{len(failed)} run folder(s) failed; fix them and run the same command again",
            file=sys.stderr,
        )
        return 1
    return 0
