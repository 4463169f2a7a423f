"""``omopso-rl report``: the report of a study (tables, statistics, figures, index.html)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis.reference_points import parse_ref_point
from ..core.errors import UserError
from ..report import PROTOCOLS, build_report
from ..report.protocols import DEFAULT_PROTOCOL
from ..run.outputs import REPORT_FOLDER, check_output, writing
from .common import add_first_trials_option, folder_path

HELP = "indicators, Table 1, ranks and tests, figures and index.html of a study"
DESCRIPTION = (
    "Read every complete run folder under RESULTS_DIR and write the reference "
    "fronts, indicators.csv, the paper's Table 1 (Markdown, LaTeX, CSV), average ranks, "
    "Friedman and Nemenyi tests, figures (PNG and SVG), summary.json and index.html "
    "(see docs/report.md). Corrupt run folders are skipped with a warning."
)


def ref_point(text: str):
    """``ENV=v1,v2[,...]`` (:func:`~omopso_rl.analysis.reference_points.parse_ref_point`)."""
    try:
        return parse_ref_point(text)
    except UserError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--ref-point ")) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "results_dir", type=folder_path, metavar="RESULTS_DIR", help="a study's output folder"
    )
    parser.add_argument(
        "--out", default=None, help="report folder to write (default: RESULTS_DIR/report)"
    )
    parser.add_argument(
        "--x-axis",
        choices=("generation", "evaluations", "steps"),
        default="generation",
        help="x axis of the indicator evolution figures; steps puts PGMORL beside the others "
        "(default: generation)",
    )
    parser.add_argument(
        "--returns",
        choices=("held-out", "training"),
        default="held-out",
        help="returns of the final sets: held-out (each run's final set re-evaluated on "
        "held-out episodes; default) or training",
    )
    parser.add_argument(
        "--hv",
        choices=("bounds", "reference-front"),
        default="bounds",
        help="HV normalisation: bounds of every final set with reference point 1.1 (default), "
        "or the reference front's ideal and nadir",
    )
    parser.add_argument(
        "--reference",
        default=None,
        help="the algorithm tested against every other one, one of the results' algorithms "
        "(a registered name, package.module:function or an installed package's name; default: "
        "omopso, else the first algorithm in the table's order, said in a warning)",
    )
    parser.add_argument(
        "--test",
        choices=("rank-sum", "signed-rank"),
        default=None,
        help="the test behind Table 1's arrows: signed-rank (paired by trial; the default for "
        "a paired study, refused for an unpaired one) or rank-sum (the default otherwise)",
    )
    parser.add_argument(
        "--protocol",
        choices=tuple(PROTOCOLS),
        default=DEFAULT_PROTOCOL,
        help="the convention of the numbers (docs/report.md): paper (undiscounted held-out "
        "returns, HV normalised on the study's final sets; the default), morl-baselines "
        "(held-out returns discounted with gamma 0.99, reference point -100 per objective) or "
        "pgmorl (undiscounted, reference point at PGMORL's origin); every protocol adds the "
        "absolute HV at its reference point (final_indicators.csv, Table 2) and protocol.csv",
    )
    parser.add_argument(
        "--ref-point",
        dest="ref_points",
        type=ref_point,
        action="append",
        default=[],
        metavar="ENV=V1,V2[,...]",
        help="the reference point of ENV's absolute HV in reward units (one value per "
        "objective), instead of the protocol's declared one (src/omopso_rl/data/"
        "reference_points.csv); repeat for several environments",
    )
    parser.add_argument(
        "--videos",
        action="store_true",
        help="also render videos of the extremes and the knee of each algorithm's best trial "
        "(needs the render extra and OpenGL through Mesa, see docs/render.md); index.html "
        "plays them",
    )
    add_first_trials_option(parser, "every job")
    parser.add_argument(
        "--force",
        action="store_true",
        help="rewrite an existing report folder (only a folder this command wrote)",
    )


def _command(args: argparse.Namespace) -> list[str]:
    """The command line of this report, every option spelled out (for its provenance)."""
    command = ["omopso-rl", "report", str(args.results_dir)]
    if args.out is not None:
        command += ["--out", str(args.out)]
    command += ["--x-axis", args.x_axis, "--returns", args.returns, "--hv", args.hv]
    if args.reference is not None:
        command += ["--reference", args.reference]
    if args.test is not None:
        command += ["--test", args.test]
    if args.first_trials is not None:
        command += ["--trials", str(args.first_trials)]
    if args.protocol != DEFAULT_PROTOCOL:
        command += ["--protocol", args.protocol]
    for env, point in args.ref_points:
        command += ["--ref-point", f"{env}={','.join(repr(float(v)) for v in point)}"]
    command += [flag for flag, on in (("--videos", args.videos), ("--force", args.force)) if on]
    return command


def run(args: argparse.Namespace) -> int:
    results = Path(args.results_dir)
    if not results.is_dir():
        raise UserError(f"{results}: no such directory")
    out = check_output(
        args.out if args.out is not None else results / "report", REPORT_FOLDER, args.force
    )
    with writing(out):
        summary = build_report(
            results,
            out,
            x_axis=args.x_axis,
            returns=args.returns,
            hv=args.hv,
            reference_algorithm=args.reference,
            videos=args.videos,
            test=args.test,
            force=args.force,
            command=_command(args),
            trials=args.first_trials,
            protocol=args.protocol,
            ref_points=dict(args.ref_points),
        )
    skipped = len(summary["skipped_runs"])
    note = f", {skipped} skipped" if skipped else ""
    videos = sum(len(e["videos"]) for per in summary["videos"].values() for e in per.values())
    if videos:
        note += f", {videos} videos"
    print(
        f"report of {summary['n_runs']} runs{note} on {summary['returns']} returns: "
        f"{out / 'index.html'}"
    )
    return 0
