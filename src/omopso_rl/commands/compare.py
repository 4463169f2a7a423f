"""``omopso-rl compare``: studies of one budget that differ in their policy set-up, side by side."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import UserError
from ..report.compare import compare_setups, load_setups, write_comparison
from ..report.protocols import DEFAULT_PROTOCOL, PROTOCOLS
from ..run.outputs import COMPARISON_FOLDER, building, check_output, writing
from .common import add_first_trials_option, comma_items, folder_path

HELP = "studies of one budget that differ in their policy set-up, on one normalisation"
DESCRIPTION = (
    "Read the run folders of two or more study folders that share one budget (swarm size, "
    "generations, episodes, episode cap, held-out episodes) and differ in their policy set-up "
    "(network, observation filter, alive shift) or an algorithm's options, normalise every "
    "held-out HV with the bounds of all of them, and write comparison.csv, comparison.json and "
    "comparison.md: per environment, algorithm and set-up the mean HV (and its worst trial), "
    "the absolute HV at the protocol's reference point, EUM, policies and held-out episode "
    "length, and each set-up tested against the first (see docs/report.md)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "studies", nargs="+", type=folder_path, metavar="STUDY_DIR", help="study folders"
    )
    parser.add_argument("--out", required=True, help="the folder to write (required)")
    parser.add_argument(
        "--labels",
        type=lambda text: comma_items(text, "label"),
        default=None,
        help="comma-separated names of the set-ups, one per study folder (default: the "
        "studies' names without their shared prefix)",
    )
    parser.add_argument(
        "--protocol",
        choices=tuple(PROTOCOLS),
        default=DEFAULT_PROTOCOL,
        help="the returns and reference points (as report's --protocol; default: paper)",
    )
    add_first_trials_option(parser, "every study's jobs")
    parser.add_argument(
        "--force", action="store_true", help="replace a comparison folder this command wrote"
    )


def run(args: argparse.Namespace) -> int:
    for study in args.studies:
        if not Path(study).is_dir():
            raise UserError(f"{study}: no such directory")
    out = check_output(args.out, COMPARISON_FOLDER, args.force)
    setups = load_setups([Path(s) for s in args.studies], args.labels, args.first_trials)
    comparison = compare_setups(setups, args.protocol)
    with writing(out), building(out) as partial:
        write_comparison(comparison, partial)
    print(
        f"comparison of {len(setups)} set-ups, {len(comparison['rows'])} runs: "
        f"{out / 'comparison.md'}"
    )
    return 0
