"""``omopso-rl sensitivity``: a global sensitivity analysis of hyper-parameters (docs/sensitivity.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..jobs.executors import check_reachable, require_ray
from ..jobs.service import FAILURES_FILE
from ..run.outputs import SENSITIVITY_FOLDER, check_output
from ..sensitivity import load, run_sensitivity
from .common import positive_int, report_failures

HELP = "sensitivity analysis of an algorithm's hyper-parameters (resumable)"
DESCRIPTION = (
    "Run every (design point, replicate, problem, algorithm) job of "
    "SENSITIVITY.toml that has no run folder under --out yet, then analyse them with SALib "
    "(Morris or Sobol): sensitivity.csv, figures, summary.json and index.html in --out. "
    "The same command resumes a stopped analysis."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sensitivity_file", metavar="SENSITIVITY.toml", help="the file")
    parser.add_argument("--out", required=True, help="the analysis folder")
    parser.add_argument(
        "--workers", type=positive_int, help="jobs run in parallel (default: all cores)"
    )
    parser.add_argument(
        "--executor", choices=("local", "ray"), help="local process pool (default) or Ray"
    )
    parser.add_argument(
        "--address", help="address of an existing Ray cluster (with --executor ray)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    check_output(args.out, SENSITIVITY_FOLDER)

    overrides = {"workers": args.workers, "executor": args.executor, "address": args.address}
    sensitivity = load(args.sensitivity_file, overrides)
    if sensitivity.executor == "ray":  # before the folder is opened: nothing is written
        require_ray()
    if sensitivity.address is not None:  # before the folder is opened: nothing is written
        check_reachable(sensitivity.address)
    out = Path(args.out)
    result = run_sensitivity(sensitivity, out, source=args.sensitivity_file, quiet=args.quiet)
    done = result.already_done + len(result.completed)
    print(
        f"sensitivity {out}: {done} of {result.total} runs done ({len(result.completed)} now), "
        f"{len(result.failures)} failed"
    )
    if result.summary is not None:
        for note in result.summary["notes"]:
            print(f"not analysed: {note}", file=sys.stderr)
        print(f"indices: {out / 'sensitivity.csv'}; page: {out / 'index.html'}")
    return report_failures(result.failures, out / FAILURES_FILE)
