"""``omopso-rl run``: one algorithm on one environment, written as a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..algorithms.registry import ALGORITHMS
from ..core.machine import cap_workers
from ..core.policies import ACTIVATIONS
from ..core.run_settings import SETTINGS
from ..evaluation import ENGINES
from ..jobs.progress import RunProgress
from ..run.folder import write_run
from ..run.folder_files import LiveHistory
from ..run.outputs import RUN_FOLDER, check_output
from ..run.runner import RunSpec, draw_front
from ..run.runner import run as run_spec
from .common import add_setting_option, add_workers_option, counted, key_value


def registry_names() -> dict[str, tuple[list[str], bool]]:
    """setting -> (the names of the registry that owns its values, whether only they may be
    given on the command line)."""
    return {"activation": (list(ACTIVATIONS), False), "engine": (sorted(ENGINES), True)}


HELP = "train a Pareto set of policies on one environment"
DESCRIPTION = (
    "Run one algorithm on one MO-Gymnasium environment (the paper's settings "
    "are the defaults) and write a run folder (see docs/run-folder.md)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--env",
        default="mo-swimmer-v5",
        help="MO-Gymnasium environment id (default: %(default)s; omopso-rl envs lists them)",
    )
    parser.add_argument(
        "--algorithm",
        default="omopso",
        help=f"one of {', '.join(ALGORITHMS)} (default: %(default)s), or a factory "
        "package.module:function (docs/extending.md)",
    )
    names = registry_names()
    for setting in SETTINGS.values():  # every declared setting that has a help text
        if setting.help:
            choices, restrict = names.get(setting.name, ([], False))
            add_setting_option(parser, setting, names=choices, restrict=restrict)
    parser.add_argument(
        "--option",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="algorithm option, e.g. --option epsilon=0.01 (repeatable; docs/algorithm.md and "
        "docs/study.md list them; default: none)",
    )
    add_workers_option(parser)
    parser.add_argument("--out", required=True, help="run folder to write (required)")
    parser.add_argument(
        "--force", action="store_true", help="replace an existing run folder (only a run folder)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument(
        "--history",
        default=None,
        type=history_file,
        metavar="FILE",
        help="write the run's history.csv to FILE as it goes, one row appended and flushed per "
        "generation, to follow a long run with tail -f (default: none)",
    )


def history_file(text: str) -> Path:
    """``--history``'s file: a name, not a folder, in a folder that exists."""
    path = Path(text)
    if not text or path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is no file name (a folder or nothing)")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: no folder {str(path.parent)!r}")
    return path


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, RUN_FOLDER, args.force)
    workers, note = cap_workers(args.workers, "--workers")
    spec = RunSpec(
        env_id=args.env,
        algorithm=args.algorithm,
        workers=workers,
        algorithm_options=dict(args.option),
        **{name: getattr(args, name) for name, s in SETTINGS.items() if s.help},
    )
    spec.check_settings()
    if note:
        print(f"omopso-rl: note: {note}", file=sys.stderr)
    shown = None if args.quiet else RunProgress(spec.generations + 1)
    live = None if args.history is None else LiveHistory(args.history)

    def progress(row: dict) -> None:
        if live is not None:
            live(row)
        if shown is not None:
            shown(row)

    try:
        record = run_spec(spec, progress=None if shown is live is None else progress)
    finally:
        if shown is not None:
            shown.close()
        if live is not None:
            live.close()
    write_run(out, record, force=args.force, figure=draw_front)
    for warning in record.config.get("warnings", []):
        print(f"omopso-rl: warning: {warning}", file=sys.stderr)
    last = {k: int(v[-1]) for k, v in record.history.items() if k != "wall_time_s"}
    print(
        f"wrote {out}: {len(record.front)} policies on the front, "
        f"{last['evaluations']} evaluations, {last['episodes']} episodes, {last['steps']} steps, "
        f"{record.history['wall_time_s'][-1]:.1f} s"
    )
    held_out = record.config.get("held_out")
    if held_out:
        print(
            f"held-out returns of the front: {counted(held_out['episodes'], 'episode')} per "
            "policy, "
            f"{held_out['steps']} steps (not part of the budget), in {out / 'held_out.csv'}"
        )
    return 0
