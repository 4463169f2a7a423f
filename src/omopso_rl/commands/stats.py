"""``omopso-rl stats``: the paper's statistics alone, on a long-form table of final values."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "stats",
        help="average ranks, Friedman, Nemenyi and rank-sum tests of a long-form table",
        description="Read a CSV with columns env, algorithm, trial, indicator, value (indicator: "
        "hv, igd_plus or gd_plus; with a generation column, as in a report's indicators.csv, "
        "only each run's last generation counts) and write the statistics as JSON "
        "(see docs/report.md).",
    )
    parser.add_argument("table", metavar="TABLE.csv", help="long-form table of indicator values")
    parser.add_argument("--out", default=None, help="JSON file to write (default: print it)")
    parser.add_argument(
        "--alpha", type=float, default=0.05, help="significance level of every test (default 0.05)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ..errors import UserError
    from ..statistics import read_table, summarise

    if not 0.0 < args.alpha < 1.0:
        raise UserError(f"--alpha must lie in (0, 1), got {args.alpha}")
    summary = summarise(read_table(args.table), alpha=args.alpha)
    text = json.dumps(summary, indent=2) + "\n"
    if args.out is None:
        print(text, end="")
    else:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"statistics of {len(summary['environments'])} environments: {out}")
    return 0
