"""Each algorithm's worst run per environment: the trial with the lowest final HV.

A mean hides a collapse: an algorithm whose runs either find a good front or never do can have
the mean of a steady one. The worst run of each environment and algorithm is the trial with the
smallest final HV on the returns shown (the HV of Table 1, held-out by default), the first in
trial order where two tie; its row gives that HV, the EUM of the same run (Table 2's), the
median HV of the algorithm's trials there and the number of trials. Files: ``worst_runs.csv``
(every digit) and ``worst_runs.md``; the page shows the same table.
"""

from __future__ import annotations

import csv
import html
from pathlib import Path

import numpy as np

from ..algorithms.names import display_name
from ..analysis.summary import Observation, order_algorithms, order_environments
from . import format as fmt
from .loading import trial_key
from .webpage import note, scroll

FILES = ("worst_runs.csv", "worst_runs.md")
FIELDS = ("env", "algorithm", "trial", "hv", "eum", "median_hv", "n_trials", "returns")


def worst_runs(
    observations: list[Observation],
    utility_rows: list[tuple],
    order: list[str] | None = None,
    returns: str = "held-out",
) -> list[dict]:
    """One row per environment and algorithm: the trial of the smallest finite final HV
    (ties: the first in trial order), its HV, its EUM (None where it has none), the median HV
    over the algorithm's trials and their number; environments and algorithms in the
    report's order."""
    hv: dict[tuple[str, str], list[tuple[str, float]]] = {}
    for o in observations:
        if o.indicator == "hv" and np.isfinite(o.value):
            hv.setdefault((o.env, o.algorithm), []).append((o.trial, float(o.value)))
    eum = {
        (env, algorithm, trial): float(value)
        for env, algorithm, trial, indicator, value in utility_rows
        if indicator == "eum"
    }
    algorithms = order_algorithms({a for _, a in hv}, order or ())
    rows = []
    for env in order_environments({e for e, _ in hv}):
        for algorithm in algorithms:
            runs = sorted(hv.get((env, algorithm), []), key=lambda tv: trial_key(tv[0]))
            if not runs:
                continue
            trial, value = min(runs, key=lambda tv: tv[1])  # min keeps the first of equal ones
            utility = eum.get((env, algorithm, trial))
            rows.append(
                {
                    "env": env,
                    "algorithm": algorithm,
                    "trial": trial,
                    "hv": value,
                    "eum": utility if utility is not None and np.isfinite(utility) else None,
                    "median_hv": float(np.median([v for _, v in runs])),
                    "n_trials": len(runs),
                    "returns": returns,
                }
            )
    return rows


def write_worst_runs(out_dir: Path, rows: list[dict]) -> None:
    """``worst_runs.csv`` and ``worst_runs.md``."""
    with open(Path(out_dir) / "worst_runs.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(FIELDS)
        for r in rows:
            writer.writerow(
                [
                    *(r[f] for f in FIELDS[:3]),
                    repr(r["hv"]),
                    "" if r["eum"] is None else repr(r["eum"]),
                    repr(r["median_hv"]),
                    r["n_trials"],
                    r["returns"],
                ]
            )
    (Path(out_dir) / "worst_runs.md").write_text(worst_runs_markdown(rows), encoding="utf-8")


def _texts(r: dict) -> list[str]:
    return [
        r["env"],
        display_name(r["algorithm"]),
        str(r["trial"]),
        fmt.fixed(r["hv"], 4),
        "–" if r["eum"] is None else f"{r['eum']:.2f}",
        fmt.fixed(r["median_hv"], 4),
        str(r["n_trials"]),
    ]


HEADER = (
    "Environment",
    "Algorithm",
    "Worst trial",
    "Its HV",
    "Its EUM",
    "Median HV",
    "Trials",
)


def caption(rows: list[dict]) -> str:
    """What the table shows, in one sentence."""
    returns = rows[0]["returns"] if rows else "held-out"
    return (
        f"Each algorithm's worst run per environment: the trial with the lowest final HV on "
        f"{returns} returns (Table 1's HV), the EUM of that same run (Table 2's), and the "
        "median HV of the algorithm's trials for comparison."
    )


def worst_runs_markdown(rows: list[dict]) -> str:
    """The table in Markdown, its caption first."""
    lines = [
        caption(rows),
        "",
        "| " + " | ".join(HEADER) + " |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    lines += ["| " + " | ".join(_texts(r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def worst_runs_html(rows: list[dict]) -> str:
    """The page's section ('' without rows)."""
    if not rows:
        return ""
    numeric = {2, 3, 4, 5, 6}

    def css(i: int) -> str:
        return " class='num'" if i in numeric else ""

    head = "".join(f"<th{css(i)}>{html.escape(h)}</th>" for i, h in enumerate(HEADER))
    body = "".join(
        "<tr>"
        + "".join(f"<td{css(i)}>{html.escape(t)}</td>" for i, t in enumerate(_texts(r)))
        + "</tr>"
        for r in rows
    )
    return (
        "<h2>Worst runs</h2>"
        + note(html.escape(caption(rows)))
        + scroll(f"<table><tr>{head}</tr>{body}</table>")
    )
