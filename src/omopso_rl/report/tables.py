"""Table 1 of the report in Markdown, LaTeX, CSV and HTML, and the HTML table of ranks."""

from __future__ import annotations

import csv
import html
import re
from pathlib import Path

import numpy as np

from ..algorithms.names import display_name
from ..analysis.indicators import INDICATOR_LABELS
from ..analysis.summary import ARROWS, FLIPPED
from . import format as fmt
from . import legend
from .legend import test_name


def format_number(value: float | None, digits: int = 4) -> str:
    """``digits`` significant digits, with no exponent for large values (12345 -> "12345")."""
    if value is None or not np.isfinite(value):
        return "–"
    if abs(value) >= 10**digits:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


_fixed = fmt.fixed


def cell_text(cell: dict, decimals: int) -> str:
    """A cell of Table 1 as text: mean, and ± std where there is one, both to ``decimals``."""
    text = _fixed(cell["mean"], decimals)
    if cell.get("std") is not None:
        text += f" ± {_fixed(cell['std'], decimals)}"
    return text


def table_decimals(summary: dict) -> dict[tuple[str, str], int]:
    """(env, indicator) -> decimals shared by every mean and std of that indicator there.

    HV: 4 decimals; IGD+ and GD+: enough for the largest mean to show four significant digits
    (0.8390, 18.77, 1877), at most six (:mod:`omopso_rl.report.format`); all the algorithms of
    an environment compare at the same precision.
    """
    decimals = {}
    for indicator in summary["indicators"]:
        for env, cells in summary[indicator]["cells"].items():
            means = [c["mean"] for c in cells.values() if c]
            decimals[(env, indicator)] = fmt.indicator_decimals(indicator, means)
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
    if summary.get("discount") is not None:  # a protocol's discounted returns (none: the paper's)
        text = text.replace(
            "Held-out returns:", f"Held-out returns discounted with γ = {summary['discount']:g}:"
        )
    method = summary.get("hv_normalisation", {}).get("method")
    if method == "bounds":
        text += (
            " HV normalised per environment to the best and worst values of every final set, "
            "reference point 1.1 (1 = ideal)."
        )
    elif method == "reference-front":
        text += " HV normalised to the reference front's ideal (1) and nadir (0), clipped."
    return text


def test_caption(summary: dict) -> str | None:
    """The sentence that tells which test a paired study's table shows (None: unpaired)."""
    if not summary.get("paired"):
        return None
    return (
        f"Arrows: {test_name(summary)}, α = {summary['alpha']}. Paired effect (table.csv's "
        "paired_effect_row): the share of trials in which the row beats the reference (ties half)."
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
    """Table 1 in Markdown: **best**, _second_, arrows of each algorithm against the reference,
    † where the best beats every other; the legend and notes under it."""
    labels = [INDICATOR_LABELS[i] for i in summary["indicators"]]
    caption = returns_caption(summary)
    lines = [caption, ""] if caption else []
    tested = test_caption(summary)
    if tested:
        lines += [tested, ""]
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
            marks = legend.cell_marks(summary, env, indicator, algorithm, cell)
            entries.append(f"{text} {marks}".strip())
        shown_env = env if env != previous else ""
        previous = env
        label = legend.algorithm_label(summary, algorithm)
        lines.append(f"| {shown_env} | {label} | " + " | ".join(entries) + " |")
    return "\n".join(lines) + "\n" + legend.markdown_legend(summary)


def _latex_escape(text: str) -> str:
    return re.sub(r"([_&%$#{}])", r"\\\1", text)


LATEX_ARROWS = {"better": r"$\uparrow$", "worse": r"$\downarrow$", "tie": r"$\leftrightarrow$"}


def table_latex(summary: dict) -> str:
    """Table 1 in LaTeX: best in bold, second in italics, the legend as comments."""
    indicators = summary["indicators"]
    lines = [
        "% Table 1: mean $\\pm$ std over trials (final generation). Best in bold, second in italics.",
        *legend.latex_legend(summary),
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
                text = f"\\textit{{{text}}}"
            arrow = LATEX_ARROWS.get(cell.get("row_vs_reference") or "", "")
            if legend.beats_all(summary, env, indicator, algorithm):
                arrow = f"{arrow} {legend.LATEX_WINNER_MARK}".strip()
            entries.append(f"{text} {arrow}".strip())
        shown_env = _latex_escape(env) if env != previous else ""
        previous = env
        lines.append(
            f"{shown_env} & {_latex_escape(legend.algorithm_label(summary, algorithm))} & "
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
    "reference",
    "row_vs_reference",
    "arrow",
    "p_value",
    "a12_row",
    "winner_beats_all",
    "vs_winner",
    "p_holm",
    "returns",
)


# The columns a paired study's table.csv has besides TABLE_CSV_COLUMNS.
PAIRED_CSV_COLUMNS = ("test", "paired_effect_row")


def write_table_csv(summary: dict, path: Path) -> None:
    """Table 1 in long form, the marks and test outcomes as columns.

    ``row_vs_reference``: this row's algorithm significantly ``better`` or ``worse`` than
    ``reference``, or ``tie``; ``a12_row``: the share of (this row's trial, reference trial)
    pairs this row wins; ``winner_beats_all``: 1 on the best row where it is significantly
    better than every other (Holm); ``vs_winner``: ``worse`` where the best row is significantly
    better than this one, ``tie`` otherwise, with ``p_holm`` its Holm-corrected p-value. A
    paired study's table also has ``test`` (the test behind the arrows) and
    ``paired_effect_row``: the share of trials in which this row beats the reference.
    """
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
                        summary["reference_algorithm"],
                        cell.get("row_vs_reference") or "",
                        cell["arrow"],
                        "" if cell.get("p_value") is None else repr(cell["p_value"]),
                        "" if cell.get("a12_row") is None else repr(cell["a12_row"]),
                        int(legend.beats_all(summary, env, indicator, algorithm)),
                        cell.get("vs_winner") or "",
                        "" if cell.get("p_holm") is None else repr(cell["p_holm"]),
                        summary.get("returns", ""),
                    ]
                    + (
                        [
                            summary["test"],
                            ""
                            if cell.get("paired_effect") is None
                            else repr(1.0 - cell["paired_effect"]),
                        ]
                        if paired
                        else []
                    )
                )


def _test_title(cell: dict) -> str:
    """The rank-sum test behind a cell's arrow, as a tooltip (empty without a test)."""
    if cell.get("p_value") is None or cell.get("a12_row") is None:
        return ""
    text = f"vs reference: p = {fmt.p_value(cell['p_value'])}, A12 = {cell['a12_row']:.2f}"
    if cell.get("paired_effect") is not None:
        text += f", paired effect = {1.0 - cell['paired_effect']:.2f}"
    return html.escape(text, quote=True)


def table_html(summary: dict) -> str:
    """Table 1 as an HTML table (marks as CSS classes; each arrow's p-value and Vargha-Delaney
    A12 as the cell's tooltip)."""
    head = "".join(f"<th class='num'>{INDICATOR_LABELS[i]}</th>" for i in summary["indicators"])
    decimals = table_decimals(summary)
    body = []
    for env, algorithm, cells in table_rows(summary):
        entries = []
        for indicator in summary["indicators"]:
            cell = cells[indicator]
            if cell is None:
                entries.append("<td></td>")
                continue
            classes = " ".join(["num", *([cell["mark"]] if cell["mark"] else [])])
            css = f' class="{classes}"'
            title = _test_title(cell)
            css += f' title="{title}"' if title else ""
            marks = legend.cell_marks(summary, env, indicator, algorithm, cell)
            text = html.escape(f"{cell_text(cell, decimals[(env, indicator)])} {marks}".strip())
            entries.append(f"<td{css}>{text}</td>")
        reference = algorithm == summary["reference_algorithm"]
        row_css = " class='reference'" if reference else ""
        body.append(
            f"<tr{row_css}><td>{html.escape(env)}</td>"
            f"<td>{html.escape(legend.algorithm_label(summary, algorithm))}</td>"
            + "".join(entries)
            + "</tr>"
        )
    return f"<table><tr><th>Environment</th><th>Algorithm</th>{head}</tr>{''.join(body)}</table>"


def design_sentence(summary: dict) -> str:
    """Which blocks the ranks and their tests use, in one or two sentences."""
    if not summary.get("paired"):
        return (
            "Unpaired design (the paper's): a block is an environment, ranked on the means "
            "over trials; Overall pools every environment × indicator block."
        )
    indicators = summary["indicators"]
    counts = sorted({summary[i]["n_blocks"] for i in indicators})
    shown = " or ".join(str(c) for c in counts) or "0"
    reference = display_name(summary["reference_algorithm"])
    return (
        f"Paired design: a block is an environment × trial ({shown} blocks per indicator), "
        "ranked on the runs' own values; Friedman and the Nemenyi CD are over those blocks, and "
        f"{reference} is tested against each other algorithm by the Wilcoxon signed-rank test "
        "paired by (environment, trial), Holm-corrected. Overall pools every environment × "
        "trial × indicator block and is descriptive only: the indicators of one run are not "
        "independent blocks, so it has no Friedman test and no CD."
    )


def _overall_label(summary: dict) -> str:
    return "Overall (descriptive)" if summary.get("overall", {}).get("descriptive") else "Overall"


def rank_table(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Average ranks (one row per algorithm), Friedman χ² and p-value, Nemenyi CD and the number
    of blocks, per indicator and pooled: the header and the rows as text."""
    names = [*summary["indicators"], "overall"]
    overall = _overall_label(summary)
    header = ["Average rank", *(INDICATOR_LABELS.get(n, overall) for n in names)]
    rows = []
    for algorithm in summary["algorithms"]:
        ranks = [summary[n]["average_ranks"].get(algorithm) for n in names]
        rows.append([display_name(algorithm), *(fmt.statistic(r) for r in ranks)])
    rows.append(
        ["Friedman χ²", *(fmt.statistic(summary[n]["friedman"]["statistic"]) for n in names)]
    )
    rows.append(
        ["Friedman p-value", *(fmt.p_value(summary[n]["friedman"]["pvalue"]) for n in names)]
    )
    rows.append(["Nemenyi CD", *(fmt.statistic(summary[n]["critical_difference"]) for n in names)])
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
            + "".join(f"<td class='num'>{html.escape(v)}</td>" for v in row[1:])
            + "</tr>"
        )
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def reference_test_table(summary: dict) -> tuple[list[str], list[list[str]]] | None:
    """A paired study's signed-rank tests of the reference against each other algorithm, per
    indicator: the row's arrow (↑ the row significantly better after Holm's correction, ↓
    worse, ↔ neither), the Holm-corrected and the raw p-value and the number of pairs; None
    for an unpaired study."""
    if not summary.get("paired"):
        return None
    indicators = summary["indicators"]
    reference = summary["reference_algorithm"]
    header = [
        f"vs {display_name(reference)}: arrow, Holm p (raw p, pairs)",
        *(INDICATOR_LABELS.get(i, i) for i in indicators),
    ]
    rows = []
    for algorithm in summary["algorithms"]:
        if algorithm == reference:
            continue
        entries = []
        for indicator in indicators:
            test = summary[indicator].get("reference_tests", {}).get(algorithm)
            if not test or test.get("p_holm") is None:
                entries.append("–")
                continue
            arrow = ARROWS[FLIPPED[test["outcome"]]]
            entries.append(
                f"{arrow} {fmt.p_value(test['p_holm'])} "
                f"({fmt.p_value(test['p_value'])}, {test['n_pairs']})"
            )
        rows.append([display_name(algorithm), *entries])
    return header, rows


def reference_tests_html(summary: dict) -> str:
    """:func:`reference_test_table` as an HTML table ('' for an unpaired study)."""
    table = reference_test_table(summary)
    if table is None:
        return ""
    header, rows = table
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        f"<tr><td>{html.escape(row[0])}</td>"
        + "".join(f"<td class='num'>{html.escape(v)}</td>" for v in row[1:])
        + "</tr>"
        for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def ranks_markdown(summary: dict) -> str:
    """The same table as :func:`ranks_html`, in Markdown; a paired study's says its design
    first and has the reference's signed-rank tests under it (an unpaired study's is the
    paper's design, the table alone)."""
    header, rows = rank_table(summary)
    lines = ["| " + " | ".join(header) + " |", "|---" + "|---:" * (len(header) - 1) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    tests = reference_test_table(summary)
    if tests is None:
        return "\n".join(lines) + "\n"
    test_header, test_rows = tests
    lines = [design_sentence(summary), "", *lines, ""]
    lines += [
        "| " + " | ".join(test_header) + " |",
        "|---" + "|---:" * (len(test_header) - 1) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in test_rows]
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
