"""Table 2 of the report: the expected utility metric (EUM) and the front's cardinality.

The MORL literature reports both beside HV (:data:`~omopso_rl.analysis.indicators.UTILITY_NAMES`). They
are computed on the same final sets as Table 1 (held-out returns by default), in raw reward
units: EUM is ``mean_w max_p w . p`` over morl-baselines' ``equally_spaced_weights(m, 50)``
(:func:`~omopso_rl.analysis.indicators.utility_weights`), so that its values compare with the MORL
papers that use that convention; ranks, Friedman and Nemenyi tests are per environment and so
need no normalisation. Table 2 has the statistics of Table 1 (mean ± std, best and second,
the reference algorithm's rank-sum arrows, ranks pooled over both numbers).

Files: ``table_utility.md``, ``table_utility.tex``, ``table_utility.csv``, ``ranks_utility.md``
and ``eum_weights/<env>.csv`` (the weight set, one column per objective); the rows of every
run join ``indicators.csv`` (per generation, training returns) and ``final_indicators.csv``.
"""

from __future__ import annotations

import csv
import html
from pathlib import Path

import numpy as np

from ..analysis.indicators import (
    ABSOLUTE_HV,
    EUM_SEED,
    EUM_WEIGHTS,
    UTILITY_NAMES,
    utility_indicators,
    utility_weights,
)
from ..analysis.summary import Observation, summarise
from .loading import RunResult, safe_name
from .tables import (
    ranks_html,
    ranks_markdown,
    returns_caption,
    table_html,
    table_latex,
    table_markdown,
    write_table_csv,
)
from .webpage import note, scroll

WEIGHTS_FOLDER = "eum_weights"
FILES = ("table_utility.md", "table_utility.tex", "table_utility.csv", "ranks_utility.md")


def generation_rows(runs: list[RunResult]) -> list[tuple]:
    """(env, algorithm, trial, generation, indicator, value) of EUM and cardinality, training."""
    rows = []
    for run in runs:
        for generation, front in zip(run.generations, run.fronts, strict=True):
            values = utility_indicators(front)
            rows += [
                (run.env, run.algorithm, run.trial, int(generation), i, values[i])
                for i in UTILITY_NAMES
            ]
    return rows


def final_rows(runs: list[RunResult], finals: dict[tuple, np.ndarray]) -> list[tuple]:
    """(env, algorithm, trial, indicator, value) of EUM and cardinality of every final set."""
    rows = []
    for run in runs:
        values = utility_indicators(finals[(run.env, run.algorithm, run.trial)])
        rows += [(run.env, run.algorithm, run.trial, i, values[i]) for i in UTILITY_NAMES]
    return rows


def utility_summary(
    rows: list[tuple],
    reference: str,
    table1: dict,
    names: dict,
    absolute: list[tuple] | None = None,
    points: dict | None = None,
) -> dict:
    """Table 2's statistics (the structure of Table 1's), with the weight set described.

    ``absolute``: the rows of the absolute HV (``hv_abs``) at the reference points ``points``
    (env -> {"point", "source"}), its own column: its cells, ranks and tests are its own, and
    the overall ranks pool EUM and cardinality only, as before it had a column."""
    options = {
        "reference": reference,
        "test": table1.get("test", "rank-sum"),
        "paired": bool(table1.get("paired")),
        "order": table1.get("algorithms"),  # Table 1's rows, so that both tables agree
    }
    summary = summarise([Observation(*row) for row in rows], indicators=UTILITY_NAMES, **options)
    if absolute:
        column = summarise(
            [Observation(*row) for row in absolute], indicators=(ABSOLUTE_HV,), **options
        )
        summary[ABSOLUTE_HV] = column[ABSOLUTE_HV]
        summary["indicators"] = [*summary["indicators"], ABSOLUTE_HV]
        summary["reference_points"] = points or {}
    summary.update(
        returns=table1.get("returns"),
        held_out_episodes=table1.get("held_out_episodes"),
        eum_weights={
            "convention": "morl-baselines equally_spaced_weights(m, 50): Riesz s-energy",
            "n_weights": EUM_WEIGHTS,
            "seed": EUM_SEED,
            "units": "raw returns (reward units)",
            "files": {env: f"{WEIGHTS_FOLDER}/{safe_name(env)}.csv" for env in names},
        },
    )
    if table1.get("discount") is not None:
        summary["discount"] = table1["discount"]
    return summary


def caption(summary: dict) -> str:
    """What Table 2 shows, in two sentences (three with the absolute HV)."""
    text = returns_caption(summary) or ""
    text = (
        f"{text} EUM: mean over {EUM_WEIGHTS} evenly spread weight vectors (Riesz s-energy, "
        f"seed {EUM_SEED}, files {WEIGHTS_FOLDER}/) of the best weighted-sum return on the final "
        "set, in raw reward units; cardinality: the number of distinct non-dominated points."
    ).strip()
    points = summary.get("reference_points")
    if ABSOLUTE_HV in summary.get("indicators", ()) and points:
        at = "; ".join(
            f"{env} ({', '.join(f'{v:g}' for v in p['point'])})" for env, p in points.items()
        )
        text += (
            f" HV at r: the hypervolume of the final set at the declared reference point r, in "
            f"reward units, not normalised (protocol.csv): {at}. Overall ranks pool EUM and "
            "cardinality."
        )
    return text


def write_utility(out_dir: Path, summary: dict, names: dict[str, list[str]]) -> None:
    """Table 2 as Markdown, LaTeX and CSV, its ranks, and the weight set of each environment."""
    out_dir = Path(out_dir)
    markdown = table_markdown(summary)
    markdown = markdown.replace(returns_caption(summary) or "\0", caption(summary), 1)
    (out_dir / "table_utility.md").write_text(markdown, encoding="utf-8")
    latex = table_latex(summary).replace("% Table 1:", "% Table 2 (EUM, cardinality):", 1)
    (out_dir / "table_utility.tex").write_text(latex, encoding="utf-8")
    write_table_csv(summary, out_dir / "table_utility.csv")
    (out_dir / "ranks_utility.md").write_text(ranks_markdown(summary), encoding="utf-8")
    folder = out_dir / WEIGHTS_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    for env, objective_names in names.items():
        with open(folder / f"{safe_name(env)}.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(objective_names)
            writer.writerows(
                [repr(float(v)) for v in row] for row in utility_weights(len(objective_names))
            )


def utility_html(summary: dict) -> str:
    """Table 2 and its ranks for the report's page ('' without them)."""
    utility = summary.get("utility")
    if not utility:
        return ""
    return "".join(
        [
            "<h2>Table 2. Expected utility and cardinality</h2>",
            note(
                f"{html.escape(caption(utility))} Statistics as in Table 1 and Figure 3 "
                "(Overall pools both)."
            ),
            scroll(table_html(utility)),
            scroll(ranks_html(utility)),
        ]
    )
