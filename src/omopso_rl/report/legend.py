"""What Table 1's marks mean, in words: its legend, the marks of a cell, and the notes that
explain numbers a reader would otherwise suspect (tests that cannot reach significance, IGD+
equal to GD+)."""

from __future__ import annotations

import html

from ..algorithms.names import display_name
from ..analysis.indicators import HIGHER_IS_BETTER, INDICATOR_LABELS
from ..analysis.winner_tests import power_notes
from .format import fixed, indicator_decimals, p_value

WINNER_MARK = "†"
LATEX_WINNER_MARK = r"$^\dagger$"
REFERENCE_TAG = "(reference)"


def algorithm_label(summary: dict, algorithm: str) -> str:
    """The algorithm's name in a table, tagged where it is the reference of the arrows."""
    name = display_name(algorithm)
    return f"{name} {REFERENCE_TAG}" if algorithm == summary["reference_algorithm"] else name


def beats_all(summary: dict, env: str, indicator: str, algorithm: str) -> bool:
    """Whether ``algorithm`` is the winner of ``env``/``indicator`` and beats every other."""
    winner = summary[indicator].get("winners", {}).get(env)
    return bool(winner and winner["winner"] == algorithm and winner["beats_all"])


def cell_marks(summary: dict, env: str, indicator: str, algorithm: str, cell: dict) -> str:
    """The arrow of a cell and the winner's mark, as text ("↑", "† ", "↓" ...)."""
    marks = [cell.get("arrow") or ""]
    if beats_all(summary, env, indicator, algorithm):
        marks.append(WINNER_MARK)
    return " ".join(m for m in marks if m)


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


def legend_sentences(summary: dict) -> list[str]:
    """The legend of Table 1 (or Table 2), one sentence per mark."""
    reference = display_name(summary["reference_algorithm"])
    alpha = summary["alpha"]
    sentences = [
        "Mean ± standard deviation over trials of each run's final set.",
        "Bold: best mean of the environment; italic: second best.",
        f"Arrows compare the row's algorithm with the reference, {reference} {REFERENCE_TAG}: "
        f"↑ significantly better than {reference}, ↓ significantly worse, ↔ no significant "
        f"difference ({test_name(summary)}, α = {alpha:g}); none in the "
        "reference's row or where a side has fewer than two trials.",
        f"{WINNER_MARK}: the best mean is significantly better than every other algorithm "
        f"(rank-sum tests of the best against each other one, Holm-corrected, α = {alpha:g}).",
        better_sentence(summary["indicators"]),
    ]
    return [s for s in sentences if s]


def _joined(labels: list[str]) -> str:
    """``["HV"]`` as "HV", ``["IGD+", "GD+"]`` as "IGD+ and GD+", three as "A, B and C"."""
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]


def better_sentence(indicators: list[str]) -> str:
    """Which way is better for the table's own indicators: "Better means higher HV, lower
    IGD+ and GD+." under Table 1, "Better means higher EUM and Cardinality." under Table 2."""
    higher = [INDICATOR_LABELS.get(i, i) for i in indicators if HIGHER_IS_BETTER.get(i, True)]
    lower = [INDICATOR_LABELS.get(i, i) for i in indicators if not HIGHER_IS_BETTER.get(i, True)]
    parts = [f"higher {_joined(higher)}"] if higher else []
    parts += [f"lower {_joined(lower)}"] if lower else []
    return f"Better means {', '.join(parts)}." if parts else ""


def _printed(cell: dict, cells: dict) -> tuple[str, str]:
    """A cell's mean and std as Table 1 prints them (IGD+ and GD+ share the rule)."""
    decimals = indicator_decimals("igd_plus", [c["mean"] for c in cells.values()])
    return fixed(cell["mean"], decimals), fixed(cell["std"], decimals)


def equal_indicator_notes(summary: dict) -> list[str]:
    """A sentence for each environment where IGD+ and GD+ print the same in every cell, saying
    why."""
    if not {"igd_plus", "gd_plus"} <= set(summary["indicators"]):
        return []
    notes = []
    references = summary.get("reference_fronts", {})
    for env in summary["environments"]:
        igd = summary["igd_plus"]["cells"].get(env, {})
        gd = summary["gd_plus"]["cells"].get(env, {})
        if not igd or set(igd) != set(gd):
            continue
        same = all(_printed(igd[a], igd) == _printed(gd[a], gd) for a in igd)
        if not same:
            continue
        size = references.get(env, {}).get("size")
        notes.append(
            f"On {env} IGD+ equals GD+ for every algorithm, as printed"
            + (
                f" (its reference front holds {size} point{'s' if size != 1 else ''})"
                if size
                else ""
            )
            + ": with a single reference point, IGD+ is the shortfall of a final set's nearest "
            "point to it and GD+ the mean shortfall of the set's points, and the two coincide "
            "where every final set holds one point (or its points fall equally short). Not a "
            "fault of the report; HV still separates the runs."
        )
    return notes


def power_sentences(summary: dict) -> list[str]:
    """Where this study's tests cannot reach significance, whatever the data."""
    labels = {i: INDICATOR_LABELS.get(i, i) for i in summary["indicators"]}
    labels["overall"] = "the pooled ranking"
    return power_notes(summary, labels)


def markdown_legend(summary: dict) -> str:
    """The legend and notes under ``table.md``."""
    notes = [*power_sentences(summary), *equal_indicator_notes(summary)]
    return "\n" + " ".join(legend_sentences(summary)) + "\n" + "".join(f"\n{n}\n" for n in notes)


def latex_legend(summary: dict) -> list[str]:
    """The legend of ``table.tex`` as comment lines."""
    sentences = [*legend_sentences(summary), *power_sentences(summary)]
    sentences += equal_indicator_notes(summary)
    text = [
        s.replace("↑", "up arrow").replace("↓", "down arrow").replace("↔", "left-right arrow")
        for s in sentences
    ]
    return [f"% {s.replace(WINNER_MARK, 'dagger')}" for s in text]


def tests_html(summary: dict) -> str:
    """Every test behind Table 1 as a table a touch screen can open: per environment and
    indicator, each algorithm against the reference (p, A12) and the best against it (Holm)."""
    reference = display_name(summary["reference_algorithm"])
    rows = []
    for indicator in summary["indicators"]:
        label = INDICATOR_LABELS.get(indicator, indicator)
        for env, cells in summary[indicator]["cells"].items():
            winner = summary[indicator].get("winners", {}).get(env)
            for algorithm, cell in cells.items():
                if winner and algorithm == winner["winner"]:
                    vs_best = "best" + (f" {WINNER_MARK}" if winner["beats_all"] else "")
                else:
                    vs_best = {"worse": "best is better", "tie": "no difference"}.get(
                        cell.get("vs_winner"), "–"
                    )
                a12 = cell.get("a12_row")
                rows.append(
                    f"<tr><td>{html.escape(env)}</td><td>{label}</td>"
                    f"<td>{html.escape(algorithm_label(summary, algorithm))}</td>"
                    f"<td>{cell.get('arrow') or '–'}</td>"
                    f"<td class='num'>{p_value(cell.get('p_value'))}</td>"
                    f"<td class='num'>{'–' if a12 is None else f'{a12:.2f}'}</td>"
                    f"<td>{vs_best}</td><td class='num'>{p_value(cell.get('p_holm'))}</td></tr>"
                )
    return (
        f"<details class='tests'><summary>Every test behind the arrows and {WINNER_MARK} "
        f"({len(rows)} rows: p-values and effect sizes)</summary><p class='note'>Against "
        f"{html.escape(reference)}: the row's arrow, the rank-sum p-value and A12, the share of "
        f"(row trial, {html.escape(reference)} trial) pairs the row wins, ties counted half (0.5: "
        "no effect; 1: the row better in every pair). Against the best: the best mean of the "
        "environment tested against each other algorithm, p-values Holm-corrected over those "
        "tests.</p><div class='scroll'><table><tr><th>Environment</th><th>Indicator</th>"
        f"<th>Algorithm</th><th>vs {html.escape(reference)}</th><th class='num'>p</th>"
        "<th class='num'>A12</th><th>vs best</th><th class='num'>Holm p</th></tr>"
        + "".join(rows)
        + "</table></div></details>"
    )
