"""Table 1 of the report in Markdown, LaTeX, CSV and HTML, and the HTML table of ranks."""

from __future__ import annotations

import csv
import html
import re
from pathlib import Path

import numpy as np

from ..plots import INDICATOR_LABELS, display_name


def format_number(value: float | None, digits: int = 4) -> str:
    """``digits`` significant digits, with no exponent for large values (12345 -> "12345")."""
    if value is None or not np.isfinite(value):
        return "–"
    if abs(value) >= 10**digits:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


SIGNIFICANT_DIGITS = 4  # of the largest mean of an indicator on an environment
MAX_DECIMALS = 6


def _fixed(value: float | None, decimals: int) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    return f"{value:.{decimals}f}"


def cell_text(cell: dict, decimals: int) -> str:
    """A cell of Table 1 as text: mean, and ± std where there is one, both to ``decimals``."""
    text = _fixed(cell["mean"], decimals)
    if cell.get("std") is not None:
        text += f" ± {_fixed(cell['std'], decimals)}"
    return text


def table_decimals(summary: dict) -> dict[tuple[str, str], int]:
    """(env, indicator) -> decimals shared by every mean and std of that indicator there.

    Enough decimals for the largest mean to show four significant digits (0.1881, 18.77,
    1877), at most six; all the algorithms of an environment compare at the same precision.
    """
    decimals = {}
    for indicator in summary["indicators"]:
        for env, cells in summary[indicator]["cells"].items():
            means = [abs(c["mean"]) for c in cells.values() if c and np.isfinite(c["mean"])]
            largest = max(means, default=0.0)
            if largest > 0:
                digits = SIGNIFICANT_DIGITS - 1 - int(np.floor(np.log10(largest)))
            else:
                digits = SIGNIFICANT_DIGITS
            decimals[(env, indicator)] = int(min(max(digits, 0), MAX_DECIMALS))
    return decimals


def returns_caption(summary: dict) -> str | None:
    """Which returns and which HV the table shows, in one sentence (None: not said)."""
    returns = summary.get("returns")
    if returns is None:
        return None
    if returns == "held-out" and summary.get("held_out_episodes") is None:
        text = "Held-out returns: test problems only, each run's final front (no episodes to draw)."
    elif returns == "held-out":
        text = (
            "Held-out returns: each run's final set re-evaluated on "
            f"{summary.get('held_out_episodes')} held-out episodes, its non-dominated subset."
        )
    else:
        text = "Training returns: each run's final front as its search estimated it."
    method = summary.get("hv_normalisation", {}).get("method")
    if method == "bounds":
        text += (
            " HV normalised per environment to the best and worst values of every final set, "
            "reference point 1.1 (1 = ideal)."
        )
    elif method == "reference-front":
        text += " HV normalised to the reference front's ideal (1) and nadir (0), clipped."
    return text


def test_name(summary: dict) -> str:
    """The test behind the arrows, as the page and the tables name it."""
    if not summary.get("paired"):
        return "two-sided Wilcoxon rank-sum test"
    if summary.get("test") == "signed-rank":
        return (
            "two-sided Wilcoxon signed-rank test paired by trial (a paired study: the "
            "algorithms of a trial start from the same policies and meet the same episodes; "
            "zero differences dropped)"
        )
    return "two-sided Wilcoxon rank-sum test, unpaired (of a paired study, asked for)"


def test_caption(summary: dict) -> str | None:
    """The sentence that tells which test a paired study's table shows (None: unpaired)."""
    if not summary.get("paired"):
        return None
    return (
        f"Arrows: {test_name(summary)}, α = {summary['alpha']}. Paired effect: the share of "
        "trials in which the reference is better (ties half)."
    )


def table_rows(summary: dict) -> list[tuple[str, str, dict[str, dict | None]]]:
    """(env, algorithm, {indicator: cell or None}) in the paper's order."""
    rows = []
    for env in summary["environments"]:
        for algorithm in summary["algorithms"]:
            cells = {
                i: summary[i]["cells"].get(env, {}).get(algorithm) for i in summary["indicators"]
            }
            if any(c is not None for c in cells.values()):
                rows.append((env, algorithm, cells))
    return rows


def table_markdown(summary: dict) -> str:
    """Table 1 in Markdown: **best**, _second_, arrows of the reference algorithm against each
    other one."""
    labels = [INDICATOR_LABELS[i] for i in summary["indicators"]]
    caption = returns_caption(summary)
    lines = [caption, ""] if caption else []
    if test_caption(summary):
        lines += [test_caption(summary), ""]
    lines += [
        "| Environment | Algorithm | " + " | ".join(labels) + " |",
        "| --- | --- | " + " | ".join("---" for _ in labels) + " |",
    ]
    decimals = table_decimals(summary)
    previous = None
    for env, algorithm, cells in table_rows(summary):
        entries = []
        for indicator in summary["indicators"]:
            cell = cells[indicator]
            if cell is None:
                entries.append("")
                continue
            text = cell_text(cell, decimals[(env, indicator)])
            if cell["mark"] == "best":
                text = f"**{text}**"
            elif cell["mark"] == "second":
                text = f"_{text}_"
            entries.append(f"{text} {cell['arrow']}".strip())
        shown_env = env if env != previous else ""
        previous = env
        lines.append(f"| {shown_env} | {display_name(algorithm)} | " + " | ".join(entries) + " |")
    return "\n".join(lines) + "\n"


def _latex_escape(text: str) -> str:
    return re.sub(r"([_&%$#{}])", r"\\\1", text)


LATEX_ARROWS = {"better": r"$\uparrow$", "worse": r"$\downarrow$", "tie": r"$\leftrightarrow$"}


def table_latex(summary: dict) -> str:
    """Table 1 in LaTeX: best in bold, second in gray (needs ``\\usepackage{xcolor}``)."""
    indicators = summary["indicators"]
    lines = [
        "% Table 1: mean $\\pm$ std over trials (final generation). Best in bold, second in gray;",
        f"% arrows: {display_name(summary['reference_algorithm'])} significantly better / worse / "
        "not different ("
        + ("rank-sum test" if not summary.get("paired") else test_name(summary))
        + ").",
        "% Needs \\usepackage{xcolor}.",
        *([f"% {returns_caption(summary)}"] if returns_caption(summary) else []),
        "\\begin{tabular}{ll" + "l" * len(indicators) + "}",
        "\\hline",
        "Environment & Algorithm & " + " & ".join(INDICATOR_LABELS[i] for i in indicators) + r" \\",
        "\\hline",
    ]
    decimals = table_decimals(summary)
    previous = None
    for env, algorithm, cells in table_rows(summary):
        if previous is not None and env != previous:
            lines.append("\\hline")
        entries = []
        for indicator in indicators:
            cell = cells[indicator]
            if cell is None:
                entries.append("")
                continue
            text = cell_text(cell, decimals[(env, indicator)]).replace(" ± ", " $\\pm$ ")
            if cell["mark"] == "best":
                text = f"\\textbf{{{text}}}"
            elif cell["mark"] == "second":
                text = f"\\textcolor{{gray}}{{{text}}}"
            arrow = LATEX_ARROWS.get(cell["vs_reference"], "")
            entries.append(f"{text} {arrow}".strip())
        shown_env = _latex_escape(env) if env != previous else ""
        previous = env
        lines.append(
            f"{shown_env} & {_latex_escape(display_name(algorithm))} & "
            + " & ".join(entries)
            + r" \\"
        )
    lines += ["\\hline", "\\end{tabular}"]
    return "\n".join(lines) + "\n"


TABLE_CSV_COLUMNS = (
    "env",
    "algorithm",
    "indicator",
    "mean",
    "std",
    "n",
    "mark",
    "vs_reference",
    "arrow",
    "p_value",
    "a12",
    "returns",
)


# The columns a paired study's table.csv has besides TABLE_CSV_COLUMNS.
PAIRED_CSV_COLUMNS = ("test", "paired_effect")


def write_table_csv(summary: dict, path: Path) -> None:
    """Table 1 in long form, the marks and test outcomes as columns (a paired study's also
    the test behind the arrows and each cell's paired effect)."""
    paired = bool(summary.get("paired"))
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TABLE_CSV_COLUMNS + (PAIRED_CSV_COLUMNS if paired else ()))
        for env, algorithm, cells in table_rows(summary):
            for indicator, cell in cells.items():
                if cell is None:
                    continue
                writer.writerow(
                    [
                        env,
                        algorithm,
                        indicator,
                        repr(cell["mean"]),
                        "" if cell["std"] is None else repr(cell["std"]),
                        cell["n"],
                        cell["mark"] or "",
                        cell["vs_reference"] or "",
                        cell["arrow"],
                        "" if cell.get("p_value") is None else repr(cell["p_value"]),
                        "" if cell.get("a12") is None else repr(cell["a12"]),
                        summary.get("returns", ""),
                    ]
                    + (
                        [
                            summary["test"],
                            ""
                            if cell.get("paired_effect") is None
                            else repr(cell["paired_effect"]),
                        ]
                        if paired
                        else []
                    )
                )


def _test_title(cell: dict) -> str:
    """The rank-sum test behind a cell's arrow, as a tooltip (empty without a test)."""
    if cell.get("p_value") is None or cell.get("a12") is None:
        return ""
    text = f"p = {cell['p_value']:.3g}, A12 = {cell['a12']:.2f}"
    if cell.get("paired_effect") is not None:
        text += f", paired effect = {cell['paired_effect']:.2f}"
    return html.escape(text, quote=True)


def table_html(summary: dict) -> str:
    """Table 1 as an HTML table (marks as CSS classes; each arrow's p-value and Vargha-Delaney
    A12 as the cell's tooltip)."""
    head = "".join(f"<th>{INDICATOR_LABELS[i]}</th>" for i in summary["indicators"])
    decimals = table_decimals(summary)
    body = []
    for env, algorithm, cells in table_rows(summary):
        entries = []
        for indicator in summary["indicators"]:
            cell = cells[indicator]
            if cell is None:
                entries.append("<td></td>")
                continue
            css = f' class="{cell["mark"]}"' if cell["mark"] else ""
            title = _test_title(cell)
            css += f' title="{title}"' if title else ""
            text = html.escape(
                f"{cell_text(cell, decimals[(env, indicator)])} {cell['arrow']}".strip()
            )
            entries.append(f"<td{css}>{text}</td>")
        body.append(
            f"<tr><td>{html.escape(env)}</td><td>{html.escape(display_name(algorithm))}</td>"
            + "".join(entries)
            + "</tr>"
        )
    return f"<table><tr><th>Environment</th><th>Algorithm</th>{head}</tr>{''.join(body)}</table>"


def rank_table(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Average ranks (one row per algorithm), Friedman χ² and p-value, Nemenyi CD and the number
    of blocks, per indicator and pooled: the header and the rows as text."""
    names = [*summary["indicators"], "overall"]
    header = ["Average rank", *(INDICATOR_LABELS.get(n, "Overall") for n in names)]
    rows = []
    for algorithm in summary["algorithms"]:
        ranks = [summary[n]["average_ranks"].get(algorithm) for n in names]
        rows.append([display_name(algorithm), *("–" if r is None else f"{r:.2f}" for r in ranks)])
    for label, key in (("Friedman χ²", "statistic"), ("Friedman p-value", "pvalue")):
        rows.append([label, *(format_number(summary[n]["friedman"][key]) for n in names)])
    rows.append(["Nemenyi CD", *(format_number(summary[n]["critical_difference"]) for n in names)])
    rows.append(["blocks", *(str(summary[n]["n_blocks"]) for n in names)])
    return header, rows


def ranks_html(summary: dict) -> str:
    """Average ranks, Friedman test and Nemenyi CD as an HTML table."""
    header, rows = rank_table(summary)
    n_algorithms = len(summary["algorithms"])
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = []
    for i, row in enumerate(rows):
        first = "td" if i < n_algorithms else "th"
        body.append(
            f"<tr><{first}>{html.escape(row[0])}</{first}>"
            + "".join(f"<td>{html.escape(v)}</td>" for v in row[1:])
            + "</tr>"
        )
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def ranks_markdown(summary: dict) -> str:
    """The same table as :func:`ranks_html`, in Markdown."""
    header, rows = rank_table(summary)
    lines = ["| " + " | ".join(header) + " |", "|---" + "|---:" * (len(header) - 1) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


EFFICIENCY_FIELDS = (
    "env",
    "algorithm",
    "baseline",
    "target_hv",
    "baseline_steps",
    "generation",
    "steps",
    "fraction",
    "final_hv",
)


def efficiency_markdown(rows: list[dict]) -> str:
    """The sample-efficiency table as Markdown: one line per environment and algorithm."""
    if not rows:
        return ""
    baseline = display_name(rows[0]["baseline"])
    lines = [
        f"| Environment | Algorithm | {baseline}'s final mean HV | {baseline}'s steps "
        "| Steps to reach it | Fraction |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        reached = r["steps"] is not None
        steps = f"{r['steps']:,.0f}" if reached else f"not reached (final {r['final_hv']:.4f})"
        fraction = f"{r['fraction']:.2f}" if r["fraction"] is not None else "–"
        lines.append(
            f"| {r['env']} | {display_name(r['algorithm'])} | {r['target_hv']:.4f} "
            f"| {r['baseline_steps']:,.0f} | {steps} | {fraction} |"
        )
    return "\n".join(lines) + "\n"
