"""``omopso-rl stats``: the paper's statistics alone, on a long-form table of final values."""

from __future__ import annotations

import argparse
import json
import sys

from ..analysis.summary import read_table, summarise
from ..run.outputs import STATS_JSON, check_output, write_text_atomic
from .common import open_unit_float

HELP = "average ranks, Friedman, Nemenyi and rank-sum tests of a long-form table"
DESCRIPTION = (
    "Read a CSV with columns env, algorithm, trial, indicator, value (indicator: "
    "hv, igd_plus or gd_plus; with a generation column, as in a report's indicators.csv, "
    "only each run's last generation counts) and write the statistics as JSON "
    "(see docs/report.md)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("table", metavar="TABLE.csv", help="long-form table of indicator values")
    parser.add_argument("--out", default=None, help="JSON file to write (default: print it)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out file (only a statistics file this command wrote)",
    )
    parser.add_argument(
        "--alpha",
        type=open_unit_float,
        default=0.05,
        help="significance level of every test, in (0, 1) (default: %(default)s)",
    )
    parser.add_argument(
        "--reference",
        default=None,
        help="the algorithm tested against every other one, one of the results' algorithms "
        "(a registered name, package.module:function or an installed package's name; default: "
        "omopso, else the first algorithm in the table's order, said in a warning)",
    )


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, STATS_JSON, args.force) if args.out is not None else None
    summary = summarise(read_table(args.table), alpha=args.alpha, reference=args.reference)
    if "reference_note" in summary:
        print(f"omopso-rl: warning: {summary['reference_note']}", file=sys.stderr)
    text = json.dumps(summary, indent=2) + "\n"
    if out is None:
        print(text, end="")
    else:
        write_text_atomic(out, text)
        print(f"statistics of {len(summary['environments'])} environments: {out}")
    return 0
