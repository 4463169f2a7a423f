"""The report's page, ``index.html``: every figure, Table 1, ranks and links to the files."""

from __future__ import annotations

import html
import json
from pathlib import Path

from ..algorithms.names import display_name
from . import legend
from .budget import ROUNDS_FILE
from .compute import BAND, CENTRE, FRONT_SOURCE
from .figures import FIGURES
from .interactive import PLAYER_SCRIPT, PLOTLY_JS, caption, clip_note
from .loading import safe_name
from .protocol_table import PROTOCOL_FILE, protocol_html
from .provenance import BUDGETS_FILE, PROVENANCE_FILE, provenance_html
from .tables import (
    design_sentence,
    ranks_html,
    reference_tests_html,
    returns_caption,
    table_html,
)
from .utility_table import FILES as UTILITY_FILES
from .utility_table import utility_html
from .webpage import REPORT_CSS, figure, files_list, head, note, scroll, write_page
from .worst_runs import FILES as WORST_FILES
from .worst_runs import worst_runs_html


def _videos_html(env: str, summary: dict) -> str:
    """The table of one environment's videos: algorithm, trial, policy, why, returns, file."""
    per = summary.get("videos", {}).get(env)
    if not per:
        return ""
    names = summary["reference_fronts"][env]["objective_names"]
    decimals = summary["reference_fronts"][env].get("returns_decimals") or [3] * len(names)
    columns = "".join(f"<th class='num'>{html.escape(n)}</th>" for n in names)
    key = safe_name(env)
    rows = []
    for algorithm, entry in per.items():
        for policy, video in entry["videos"].items():
            returns = "".join(
                f"<td class='num'>{v:.{d}f}</td>"
                for v, d in zip(video["returns"], decimals, strict=True)
            )
            text = caption(algorithm, entry["trial"], int(policy), video, names, decimals)
            play = (
                f"return omopsoPlay({html.escape(json.dumps(key))}, "
                f"{html.escape(json.dumps(video['file']))}, {html.escape(json.dumps(text))})"
            )
            length = video.get("seconds")
            rows.append(
                f"<tr><td>{html.escape(display_name(algorithm))}</td>"
                f"<td class='num'>{html.escape(str(entry['trial']))}</td>"
                f"<td class='num'>{html.escape(policy)}</td>"
                f"<td>{html.escape(', '.join(video['roles']))}</td>{returns}"
                f"<td class='num'>{'–' if length is None else f'{length:.2f}'}</td>"
                f"<td><a href='{html.escape(video['file'])}' onclick=\"{play}\">play</a></td>"
                "</tr>"
            )
    short = [v for e in per.values() for v in e["videos"].values() if "ended" in clip_note(v)]
    capped = [v for e in per.values() for v in e["videos"].values() if "cap" in clip_note(v)]
    notes = (
        note(
            f"{len(short)} clips last under 3 s: their episode ended early (the environment "
            "stops an episode once the body falls or leaves its healthy range); they loop."
        )
        if short
        else ""
    )
    if capped:
        notes += note(
            f"{len(capped)} clips last under 3 s because the study caps episodes at that many "
            "steps; they loop."
        )
    return (
        f"<details><summary>{len(rows)} videos of {html.escape(env)}: returns of the rendered "
        "episode (the points show held-out means); play opens it in the player above"
        f"</summary>{notes}<div class='scroll'><table><tr><th>Algorithm</th>"
        "<th class='num'>Trial</th><th class='num'>Policy</th>"
        f"<th>Shows</th>{columns}<th class='num'>Seconds</th><th>Video</th></tr>{''.join(rows)}"
        "</table></div></details>"
    )


def _efficiency_html(summary: dict) -> list[str]:
    rows = summary.get("sample_efficiency") or []
    if not rows:
        return []
    baseline = html.escape(display_name(rows[0]["baseline"]))
    parts = [
        "<h2>Sample efficiency</h2>",
        note(
            f"Environment steps each algorithm needs to reach {baseline}'s final mean HV "
            "(training returns, mean over trials, first generation that reaches it), and that "
            f"as a fraction of {baseline}'s steps; – where it is not reached."
        ),
        "<div class='scroll'><table><tr><th>Environment</th><th>Algorithm</th>"
        f"<th class='num'>Target HV</th><th class='num'>{baseline}'s steps</th>"
        "<th class='num'>Steps</th><th class='num'>Fraction</th></tr>",
    ]
    for r in rows:
        steps = "–" if r["steps"] is None else f"{r['steps']:,.0f}"
        fraction = "–" if r["fraction"] is None else f"{r['fraction']:.2f}"
        parts.append(
            f"<tr><td>{html.escape(r['env'])}</td>"
            f"<td>{html.escape(display_name(r['algorithm']))}</td>"
            f"<td class='num'>{r['target_hv']:.4f}</td><td class='num'>{r['baseline_steps']:,.0f}</td>"
            f"<td class='num'>{steps}</td><td class='num'>{fraction}</td></tr>"
        )
    parts.append("</table></div>")
    return parts


def _heading(key: str) -> str:
    return f"<h2>{html.escape(FIGURES[key].heading)}</h2>"


def _panel(key: str, name: str, stem: str) -> str:
    report_figure = FIGURES[key]
    return figure(stem, report_figure.caption(name), wide=report_figure.wide)


def _panels(key: str, figures: dict) -> list[str]:
    """The panels of figure ``key`` (``figures``: :func:`~omopso_rl.report.figures.draw_figures`)."""
    return [_panel(key, name, stem) for name, stem in figures[key].items()]


def _study_name(provenance: dict | None, summary: dict) -> str:
    name = ((provenance or {}).get("study") or {}).get("name")
    return name or Path(summary["results_dir"]).name


def write_index(
    out_dir: Path,
    summary: dict,
    figures: dict,
    x_axis: str,
    interactive: dict[str, str] | None = None,
    provenance: dict | None = None,
) -> Path:
    """index.html: fronts (Fig. 1), evolution (Fig. 2), Table 1, ranks and CD diagrams (Fig. 3).

    ``interactive``: env -> the HTML of its interactive front (needs ``plotly.min.js``);
    ``provenance``: :func:`~omopso_rl.report.provenance.provenance`, shown at the top.
    """
    interactive = interactive or {}
    alpha = summary["alpha"]
    skipped = summary["skipped_runs"]
    scripts = [f"<script src='{PLOTLY_JS}'></script>", f"<script>{PLAYER_SCRIPT}</script>"]
    parts = [
        *head(
            f"omopso-rl report: {_study_name(provenance, summary)}",
            REPORT_CSS,
            lang="en",
            viewport=True,
            scripts=scripts if interactive else ["", ""],
        ),
        f"<h1>omopso-rl report: {html.escape(_study_name(provenance, summary))}</h1>",
        provenance_html(provenance, summary["trials"]) if provenance else "",
        f"<p>{summary['n_runs']} runs from <code>{html.escape(summary['results_dir'])}</code>: "
        f"{len(summary['environments'])} environments, "
        f"{', '.join(display_name(a) for a in summary['algorithms'])}.</p>",
    ]
    caption = returns_caption(summary)
    if caption:
        training_note = (
            " Figure 2 shows training returns: the fronts of every generation exist only as the "
            "search estimated them."
            if summary.get("returns") != "training"
            else ""
        )
        parts.append(
            note(
                f"<strong>Returns shown.</strong> {html.escape(caption)} Figure 1, Table 1, the "
                f"ranks, tests and Figure 3 use them.{training_note}",
                "returns",
            )
        )
    if skipped:
        items = "".join(
            f"<li><code>{html.escape(s['path'])}</code>: {html.escape(s['reason'])}</li>"
            for s in skipped
        )
        parts.append(note(f"{len(skipped)} run folder(s) skipped:") + f"<ul>{items}</ul>")
    parts.append(_heading("fronts"))
    has_videos = bool(summary.get("videos"))
    parts.append(
        note(
            f"Final sets on {summary.get('returns', 'training')} returns, {FRONT_SOURCE}, over "
            "the reference front (dark grey rings: the non-dominated union of every run's "
            "final set). Hover a point for its algorithm, trial, policy (the row of the run's "
            "front.csv) and returns; with three or more objectives every pair of objectives "
            "has a panel, and a point is the same policy in each."
            + (
                " Ringed points have a video (the best policy on each objective and the knee, "
                "the policy nearest the ideal point once the final set is scaled to [0, 1]): "
                "click one to play it."
                if has_videos
                else ""
            )
            + " Below each, the static figure; click it for its SVG."
        )
    )
    for env, stem in figures["fronts"].items():
        parts.append(f"<h3>{html.escape(env)}</h3>")
        parts.append(interactive.get(env, ""))
        parts.append(_videos_html(env, summary))
        parts.append(_panel("fronts", env, stem))
    parts.append(_heading("evolution"))
    if summary.get("hv_normalisation", {}).get("method") == "bounds":
        hv_text = (
            "HV normalised per environment to the best and worst values of the final fronts, "
            "reference point 1.1 (higher is better)"
        )
    else:
        hv_text = "HV normalised to the reference front's ideal and nadir (higher is better)"
    parts.append(
        note(
            "Training returns (the search's own estimates at every generation). "
            f"Line: {CENTRE} per {x_axis}; band: {BAND}, which stays inside each indicator's "
            f"range. {hv_text}; IGD+ and GD+ in reward units against the reference front of "
            "the final fronts on training returns (lower is better)."
        )
    )
    parts += _panels("evolution", figures)
    parts += _efficiency_html(summary)
    parts.append("<h2>Table 1. Final indicators</h2>")
    parts.append(
        note(
            f"{html.escape(caption or '')} "
            + html.escape(" ".join(legend.legend_sentences(summary)))
            + " HV to 4 decimals; IGD+ and GD+ to the decimals that give the largest mean of "
            "the environment four significant digits, std alike. Cells with a dotted underline "
            "show their test's p-value and A12 on hover"
            + (
                " (and the paired effect: the share of trials in which the row beats the "
                "reference, ties half)"
                if summary.get("paired")
                else ""
            )
            + "; every test is listed under the table."
        )
    )
    caveats = [*legend.power_sentences(summary), *legend.equal_indicator_notes(summary)]
    parts += [note(html.escape(n), "note caveat") for n in caveats]
    if summary["reference_algorithm"] not in summary["algorithms"]:
        reference = html.escape(display_name(summary["reference_algorithm"]))
        parts.append(note(f"No {reference} runs: no arrows."))
    parts.append(scroll(table_html(summary)))
    parts.append(legend.tests_html(summary))
    parts.append(worst_runs_html(summary.get("worst_runs") or []))
    parts.append(_heading("cd"))
    paired = bool(summary.get("paired"))
    parts.append(
        note(f"<strong>Design.</strong> {html.escape(design_sentence(summary))}", "returns")
    )
    ranked = (
        "Average rank over the environment × trial blocks (1 = best) on the runs' own values; "
        "Overall, descriptive, pools them over the indicators. "
        if paired
        else "Average rank over environments (1 = best) on the per-environment means; Overall "
        "pools every environment × indicator block. "
    )
    parts.append(
        note(
            ranked + "Friedman χ² with tie correction (a "
            "p-value below α says that the algorithms' ranks are not all alike); Nemenyi "
            f"critical difference at α = {alpha}: two algorithms differ where their average "
            "ranks differ by at least the CD. In the diagrams (best at the left), algorithms "
            "joined by a bar are not significantly different. Ranks, χ² and CD to 2 decimals, "
            "p-values to 3."
        )
    )
    parts.append(scroll(ranks_html(summary)))
    if paired:
        reference = html.escape(display_name(summary["reference_algorithm"]))
        parts.append(
            note(
                f"{reference} against each other algorithm, per indicator: two-sided Wilcoxon "
                "signed-rank test over every (environment, trial) pair both have, the p-values "
                "Holm-corrected over the comparisons; the arrow is the row's side (↑ the row "
                f"significantly better than {reference}, ↓ worse, ↔ neither)."
            )
        )
        parts.append(scroll(reference_tests_html(summary)))
    parts += _panels("cd", figures)
    parts.append(utility_html(summary))
    if "protocol" in summary:
        parts.append(protocol_html(summary["protocol"], summary.get("protocol_table", [])))
    links = [
        "summary.json",
        "final_indicators.csv",
        "indicators.csv",
        "table.md",
        "table.tex",
        "table.csv",
        "sample_efficiency.csv",
        "budget_fractions.md",
        "run_costs.md",
        *([f"{ROUNDS_FILE}.md"] if summary.get("pgmorl_rounds") else []),
        "ranks.md",
        *([PROTOCOL_FILE] if "protocol" in summary else []),
        PROVENANCE_FILE,
        *([BUDGETS_FILE] if provenance and provenance.get("budgets_file") else []),
        *(UTILITY_FILES if summary.get("utility") else ()),
        *WORST_FILES,
    ]
    links += [
        entry["index"] for per in summary.get("videos", {}).values() for entry in per.values()
    ]
    links += [f"reference_fronts/{safe_name(e)}.csv" for e in summary["environments"]]
    return write_page(out_dir, [*parts, *files_list(links)])
