"""What pairing buys: the spread of the HV difference between two algorithms, paired against
unpaired, and how many environments each design calls significant.

    python benchmarks/pairing_power.py PAIRED_STUDY UNPAIRED_STUDY [--trials 5 10]
        [--reference omopso] [--other omopso-plus] [--returns held-out]

Both folders are study folders (e.g. ``results/paired`` of studies/paired.toml and
``results/confirm`` of studies/confirm.toml). Each run's final set is scored by HV on the
report's default normalisation (per environment, the bounds of every final set), with the
bounds taken over both studies together, so that both designs are measured on one scale.
UNPAIRED_STUDY may instead be a report's ``final_indicators.csv`` (e.g.
``docs/confirm/final_indicators.csv``, whose run folders are not kept): each design is then on
the HV scale of its own report, and the scale-free column to compare is ``SD / independent SD``
(below). For
each number of trials ``n`` (the first ``n`` trials of each study; trials are independent), per
environment: the standard deviation over trials of ``HV(reference, k) - HV(other, k)`` (in the
paired study the difference within trial ``k``; in the unpaired one the same formula on trial
``k`` of each algorithm as it ran, which shares nothing), the SD the difference would have if
the two algorithms' trials were independent (``sqrt(var(reference) + var(other))`` over the
same trials) and the ratio of the two (about 1 for an unpaired design; below 1 where pairing
removes shared noise), and the p-value of the test each
design allows: the signed-rank test paired by trial, the rank-sum test unpaired. The last line
of each table counts the environments with p < 0.05.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from omopso_rl.analysis.indicators import compute_indicators, reference_front
from omopso_rl.analysis.summary import ALPHA, order_environments, rank_sum, signed_rank
from omopso_rl.core.errors import UserError
from omopso_rl.report.indicator_values import environment_bounds, final_episodes, final_set
from omopso_rl.report.loading import is_paired, load_results, trial_key


def final_hv(folders: dict[str, Path], returns: str) -> dict[tuple[str, str, str, str], float]:
    """(design, env, algorithm, trial) -> HV of the run's final set, bounds over all designs."""
    runs = {
        design: load_results(folder, lambda message: None)[0] for design, folder in folders.items()
    }
    if not is_paired(runs["paired"]):
        raise UserError(f"{folders['paired']} is not a paired study (paired = true)")
    values = {}
    environments = {r.env for design_runs in runs.values() for r in design_runs}
    for env in environments:
        members = [(d, r) for d, design_runs in runs.items() for r in design_runs if r.env == env]
        fronts = [final_set(r, returns) for _, r in members]
        bounds, _ = environment_bounds(fronts, [final_episodes(r, returns) for _, r in members])
        reference = reference_front(fronts)
        for (design, run), front in zip(members, fronts, strict=True):
            hv = compute_indicators(front, reference, bounds=bounds)["hv"]
            values[(design, env, run.algorithm, run.trial)] = hv
    return values


def csv_hv(path: Path, design: str) -> dict[tuple[str, str, str, str], float]:
    """(design, env, algorithm, trial) -> HV from a report's ``final_indicators.csv``."""
    try:
        with open(path, newline="") as handle:
            rows = list(csv.DictReader(handle))
        return {
            (design, r["env"], r["algorithm"], r["trial"]): float(r["value"])
            for r in rows
            if r["indicator"] == "hv"
        }
    except (OSError, KeyError, ValueError) as error:
        raise UserError(f"{path}: not a report's final_indicators.csv ({error})") from None


def power_rows(
    values: dict, reference: str, other: str, trials: int, alpha: float = ALPHA
) -> list[dict]:
    """One row per environment: SD of the difference and p-value, paired and unpaired."""
    rows = []
    for env in order_environments({key[1] for key in values}):
        row = {"env": env}
        for design in ("paired", "unpaired"):
            labels = sorted(
                {t for (d, e, a, t) in values if d == design and e == env and a == reference}
                & {t for (d, e, a, t) in values if d == design and e == env and a == other},
                key=trial_key,
            )[:trials]
            ours = np.array([values[(design, env, reference, t)] for t in labels])
            theirs = np.array([values[(design, env, other, t)] for t in labels])
            difference = ours - theirs
            test = signed_rank if design == "paired" else rank_sum
            result = test(ours, theirs, True, alpha) if len(labels) >= 2 else None
            row[f"{design}_trials"] = len(labels)
            row[f"{design}_mean"] = float(difference.mean()) if len(labels) else None
            row[f"{design}_sd"] = float(difference.std(ddof=1)) if len(labels) > 1 else None
            row[f"{design}_independent_sd"] = (
                float(np.sqrt(ours.var(ddof=1) + theirs.var(ddof=1))) if len(labels) > 1 else None
            )
            row[f"{design}_ratio"] = (
                row[f"{design}_sd"] / row[f"{design}_independent_sd"]
                if row[f"{design}_sd"] is not None and row[f"{design}_independent_sd"]
                else None
            )
            row[f"{design}_p"] = None if result is None else result["p_value"]
        rows.append(row)
    return rows


def generation_ratios(
    indicators_csv: Path, reference: str, other: str, generations: list[int]
) -> dict[int, dict[str, float | None]]:
    """generation -> env -> SD of the training-HV difference over the SD it would have with
    independent trials, from a paired study's report (``indicators.csv``): 0 at generation 0,
    where both algorithms evaluate the same policies on the same episodes."""
    hv: dict[tuple[str, int, str], dict[str, float]] = {}
    with open(indicators_csv, newline="") as handle:
        for r in csv.DictReader(handle):
            if r["indicator"] == "hv":
                key = (r["env"], int(r["generation"]), r["algorithm"])
                hv.setdefault(key, {})[r["trial"]] = float(r["value"])
    out: dict[int, dict[str, float | None]] = {}
    for g in generations:
        out[g] = {}
        for env in order_environments({k[0] for k in hv}):
            ours, theirs = hv.get((env, g, reference), {}), hv.get((env, g, other), {})
            labels = sorted(set(ours) & set(theirs), key=trial_key)
            x = np.array([ours[t] for t in labels])
            y = np.array([theirs[t] for t in labels])
            independent = np.sqrt(x.var(ddof=1) + y.var(ddof=1)) if len(labels) > 1 else 0.0
            out[g][env] = float((x - y).std(ddof=1) / independent) if independent > 0 else None
    return out


def _number(value: float | None, digits: int = 4) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def markdown(rows: list[dict], trials: int, alpha: float = ALPHA) -> str:
    """The table of one trial count, with the significant environments counted."""
    lines = [
        f"{trials} trials | paired SD | unpaired SD | paired SD / independent SD "
        "| unpaired SD / independent SD | paired p (signed-rank) "
        "| unpaired p (rank-sum) | paired mean | unpaired mean",
        "---|---:|---:|---:|---:|---:|---:|---:|---:",
    ]
    for r in rows:
        lines.append(
            f"{r['env']} ({r['paired_trials']}/{r['unpaired_trials']}) "
            f"| {_number(r['paired_sd'])} | {_number(r['unpaired_sd'])} "
            f"| {_number(r['paired_ratio'], 2)} | {_number(r['unpaired_ratio'], 2)} "
            f"| {_number(r['paired_p'], 3)} | {_number(r['unpaired_p'], 3)} "
            f"| {_number(r['paired_mean'])} | {_number(r['unpaired_mean'])}"
        )

    def significant(design: str) -> int:
        return sum(r[f"{design}_p"] is not None and r[f"{design}_p"] < alpha for r in rows)

    lines.append(
        f"significant (p < {alpha}) | | | | | {significant('paired')} of {len(rows)} "
        f"| {significant('unpaired')} of {len(rows)} | |"
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paired", type=Path, help="a paired study's folder")
    parser.add_argument(
        "unpaired",
        type=Path,
        help="an unpaired study's folder, or its report's final_indicators.csv",
    )
    parser.add_argument("--trials", type=int, nargs="+", default=[5, 10])
    parser.add_argument("--reference", default="omopso")
    parser.add_argument("--other", default="omopso-plus")
    parser.add_argument("--returns", choices=("held-out", "training"), default="held-out")
    parser.add_argument(
        "--generations-of",
        type=Path,
        help="a report of the paired study: also print, per generation, the ratio of the "
        "training-HV difference's SD to the independent one (its indicators.csv)",
    )
    parser.add_argument("--generations", type=int, nargs="+", default=[0, 1, 2, 5, 10, 20])
    args = parser.parse_args(argv)
    try:
        if args.unpaired.is_file():
            values = {**final_hv({"paired": args.paired}, args.returns)}
            values.update(csv_hv(args.unpaired, "unpaired"))
        else:
            values = final_hv({"paired": args.paired, "unpaired": args.unpaired}, args.returns)
    except UserError as error:
        print(f"pairing_power: error: {error}", file=sys.stderr)
        return 2
    print(
        f"HV of {args.reference} minus HV of {args.other}, {args.returns} returns "
        "(env (paired trials/unpaired trials)):\n"
    )
    for trials in args.trials:
        print(markdown(power_rows(values, args.reference, args.other, trials), trials))
    if args.generations_of is not None:
        ratios = generation_ratios(
            args.generations_of / "indicators.csv", args.reference, args.other, args.generations
        )
        envs = list(next(iter(ratios.values())))
        print("generation | " + " | ".join(envs) + " | mean")
        print("---:|" + "---:|" * len(envs) + "---:")
        for g, per in ratios.items():
            known = [v for v in per.values() if v is not None]
            mean = float(np.mean(known)) if known else None
            cells = [_number(per[e], 2) for e in envs]
            print(f"{g} | " + " | ".join(cells) + f" | {_number(mean, 2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
