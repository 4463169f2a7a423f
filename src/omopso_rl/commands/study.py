"""``omopso-rl study``: every job of a study file, in parallel, resumable (docs/study.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..algorithms.registry import ALGORITHMS
from ..core.run_settings import SETTINGS
from ..jobs.budgets import BUDGETS_FILE
from ..jobs.executors import check_reachable, require_ray
from ..run.outputs import STUDY_FOLDER, check_output
from ..study import (
    FAILURES_FILE,
    SCHEMA,
    budget_table,
    check_reuse,
    load_study,
    run_study,
)
from .common import add_setting_option, comma_items, key_value, positive_int, report_failures
from .run import registry_names


def _names(text: str) -> list[str]:
    return comma_items(text, "names")


def algorithm_option(text: str) -> tuple[tuple[str, str], object]:
    """``"omopso.epsilon=0.01"`` -> ``(("omopso", "epsilon"), 0.01)``: an option of one
    algorithm of the study, its value read as ``run --option``'s (:func:`.common.key_value`).
    The algorithm is all before the last dot (a factory path holds dots; an option never)."""
    key, value = key_value(text)
    algorithm, dot, name = key.rpartition(".")
    if not dot or not algorithm.strip() or not name.strip():
        raise argparse.ArgumentTypeError(f"expected ALGORITHM.KEY=VALUE, got {text!r}")
    return (algorithm.strip(), name.strip()), value


# The run settings that a study option overrides: every one of the study file's [run] table.
OVERRIDES = [
    setting for setting in SETTINGS.values() if setting.help and setting.name in SCHEMA["run"]
]


HELP = "run a whole comparison study (resumable)"
DESCRIPTION = (
    "Run every (environment, algorithm, trial) job of STUDY.toml that has no "
    "run folder under --out yet; the same command resumes a stopped study. Options "
    "override the file; without them the file's settings hold (docs/study.md gives their "
    "defaults). One process at a time per folder: a second one is refused."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study_file", metavar="STUDY.toml", help="the study file")
    parser.add_argument("--out", required=True, help="the study folder (required)")
    parser.add_argument(
        "--envs",
        type=_names,
        help="comma-separated MO-Gymnasium environment ids (default: the file's; "
        "omopso-rl envs lists them)",
    )
    parser.add_argument(
        "--algorithms",
        type=_names,
        help=f"comma-separated, from {', '.join(ALGORITHMS)} (default: the file's)",
    )
    parser.add_argument(
        "--trials",
        type=positive_int,
        help="trials per environment and algorithm (default: the file's)",
    )
    names = registry_names()
    for setting in OVERRIDES:
        choices, restrict = names.get(setting.name, ([], False))
        add_setting_option(parser, setting, names=choices, restrict=restrict, study=True)
    parser.add_argument(
        "--option",
        type=algorithm_option,
        action="append",
        default=[],
        metavar="ALGORITHM.KEY=VALUE",
        help="an option of one algorithm of the study, over the file's [algorithm_options], "
        "e.g. --option omopso.epsilon=0.01 or --option omopso.inertia=0.3,0.3 (a list with or "
        "without brackets, as run --option takes; repeatable; default: the file's)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        help="jobs run in parallel; capped to the cores and to what fits in memory "
        "(default: the file's, else all cores)",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        help="local process pool or Ray (default: the file's, else local)",
    )
    parser.add_argument(
        "--address", help="address of an existing Ray cluster, with --executor ray (default: none)"
    )
    parser.add_argument(
        "--reuse",
        action="append",
        default=[],
        metavar="FOLDER",
        help="another study folder whose finished runs are copied where they are the runs "
        "this study would make (the same environment, algorithm, trial, settings and job seed, "
        "made with the same package versions), instead of running them again; may be repeated",
    )
    parser.add_argument(
        "--shard",
        type=shard_of,
        default=None,
        metavar="I/N",
        help="run only shard I of N (jobs I, I+N, I+2N, ... of the study), e.g. one cluster job "
        "per shard, each with its own --out; merge the shards' folders with --reuse "
        "(docs/study.md, 'A cluster without Ray'; default: every job)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def shard_of(text: str) -> tuple[int, int]:
    """``"2/8"`` -> ``(2, 8)``: shard 2 of 8 (shards counted from 0)."""
    index, sep, count = text.partition("/")
    try:
        shard = (int(index), int(count))
    except ValueError:
        shard = None
    if not sep or shard is None or not (shard[1] >= 1 and 0 <= shard[0] < shard[1]):
        raise argparse.ArgumentTypeError(f"expected I/N with 0 <= I < N, got {text!r}")
    return shard


def run(args: argparse.Namespace) -> int:
    check_output(args.out, STUDY_FOLDER)

    overrides = {
        "environments": args.envs,
        "algorithms": args.algorithms,
        "trials": args.trials,
        **{setting.name: getattr(args, setting.name) for setting in OVERRIDES},
        "algorithm_options": args.option,
        "workers": args.workers,
        "executor": args.executor,
        "address": args.address,
    }
    study = load_study(args.study_file, overrides)
    reuse = check_reuse(args.reuse, args.out)
    if study.executor == "ray":  # before the folder is opened: nothing is written
        require_ray()
    if study.address is not None:  # before the folder is opened: nothing is written
        check_reachable(study.address)
    out = Path(args.out)
    result = run_study(
        study, out, source=args.study_file, quiet=args.quiet, reuse=reuse, shard=args.shard
    )
    if not result.completed and not result.failures:
        print(f"study {out} is complete: {result.total} runs, nothing to do")
    else:
        copied = f", {len(result.reused)} of them copied" if result.reused else ""
        print(
            f"study {out}: {result.already_done + len(result.completed)} of {result.total} runs "
            f"done ({len(result.completed)} now{copied}), {len(result.failures)} failed"
        )
    if result.budgets:
        print(budget_table(result.budgets))
        print(f"budgets of every run: {out / BUDGETS_FILE}")
    return report_failures(result.failures, out / FAILURES_FILE)
