"""The report's page, ``index.html``: every figure, Table 1, ranks and links to the files."""

from __future__ import annotations

import html
from pathlib import Path

from ..plots import INDICATOR_LABELS, display_name
from .figures import BAND, CENTRE, FRONT_SOURCE
from .interactive import PLOTLY_JS
from .loading import safe_name
from .tables import ranks_html, returns_caption, table_html
from .utility import FILES as UTILITY_FILES
from .utility import utility_html

_CSS = """
body { font-family: sans-serif; max-width: 1300px; margin: 2em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figure img { max-width: 620px; width: 100%; border: 1px solid #eee; }
figure.wide img { max-width: 1250px; }
figcaption { font-size: 0.9em; color: #555; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f3f3f3; }
td.best { font-weight: bold; } td.second { color: #888; }
.note { color: #555; font-size: 0.9em; }
.front-row { display: flex; flex-wrap: wrap; align-items: flex-start; gap: 1em; margin: 1em 0; }
.player { width: 330px; }
.player video { display: none; width: 320px; height: 240px; background: #000; }
details { margin: 0.5em 0 1.5em; }
.returns { background: #f6f6ee; padding: 0.5em 0.8em; border-left: 3px solid #bb9; }
"""


def _figure_html(stem: str, caption: str, wide: bool = False) -> str:
    stem_html = html.escape(stem)
    css = ' class="wide"' if wide else ""
    return (
        f'<figure{css}><a href="{stem_html}.svg"><img src="{stem_html}.png" alt="{html.escape(caption)}">'
        f"</a><figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _videos_html(env: str, summary: dict) -> str:
    """The table of one environment's videos: algorithm, trial, policy, why, returns, file."""
    per = summary.get("videos", {}).get(env)
    if not per:
        return ""
    names = summary["reference_fronts"][env]["objective_names"]
    head = "".join(f"<th>{html.escape(n)}</th>" for n in names)
    rows = []
    for algorithm, entry in per.items():
        for policy, video in entry["videos"].items():
            returns = "".join(f"<td>{v:.4g}</td>" for v in video["returns"])
            rows.append(
                f"<tr><td>{html.escape(display_name(algorithm))}</td>"
                f"<td>{html.escape(str(entry['trial']))}</td><td>{html.escape(policy)}</td>"
                f"<td>{html.escape(', '.join(video['roles']))}</td>{returns}"
                f"<td><a href='{html.escape(video['file'])}'>{html.escape(video['file'])}</a></td>"
                "</tr>"
            )
    return (
        f"<details><summary>{len(rows)} videos of {html.escape(env)} (returns of the rendered "
        "episode)</summary><table><tr><th>Algorithm</th><th>Trial</th><th>Policy</th>"
        f"<th>Shows</th>{head}<th>File</th></tr>{''.join(rows)}</table></details>"
    )


def _efficiency_html(summary: dict) -> list[str]:
    rows = summary.get("sample_efficiency") or []
    if not rows:
        return []
    baseline = html.escape(display_name(rows[0]["baseline"]))
    parts = [
        "<h2>Sample efficiency</h2>",
        f"<p class='note'>Environment steps each algorithm needs to reach {baseline}'s final mean "
        f"HV (training returns, mean over trials, first generation that reaches it), and that as "
        f"a fraction of {baseline}'s steps; – where it is not reached.</p>",
        "<table><tr><th>Environment</th><th>Algorithm</th><th>Target HV</th>"
        f"<th>{baseline}'s steps</th><th>Steps</th><th>Fraction</th></tr>",
    ]
    for r in rows:
        steps = "–" if r["steps"] is None else f"{r['steps']:,.0f}"
        fraction = "–" if r["fraction"] is None else f"{r['fraction']:.2f}"
        parts.append(
            f"<tr><td>{html.escape(r['env'])}</td>"
            f"<td>{html.escape(display_name(r['algorithm']))}</td>"
            f"<td>{r['target_hv']:.4f}</td><td>{r['baseline_steps']:,.0f}</td>"
            f"<td>{steps}</td><td>{fraction}</td></tr>"
        )
    parts.append("</table>")
    return parts


def write_index(
    out_dir: Path,
    summary: dict,
    figures: dict,
    x_axis: str,
    interactive: dict[str, str] | None = None,
) -> Path:
    """index.html: fronts (Fig. 1), evolution (Fig. 2), Table 1, ranks and CD diagrams (Fig. 3).

    ``interactive``: env -> the HTML of its interactive front (needs ``plotly.min.js``).
    """
    interactive = interactive or {}
    alpha = summary["alpha"]
    skipped = summary["skipped_runs"]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>omopso-rl report</title>",
        f"<style>{_CSS}</style>",
        f"<script src='{PLOTLY_JS}'></script>" if interactive else "",
        "</head><body>",
        "<h1>omopso-rl report</h1>",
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
            f"<p class='returns'><strong>Returns shown.</strong> {html.escape(caption)} "
            f"Figure 1, Table 1, the ranks, tests and Figure 3 use them.{training_note}</p>"
        )
    if skipped:
        items = "".join(
            f"<li><code>{html.escape(s['path'])}</code>: {html.escape(s['reason'])}</li>"
            for s in skipped
        )
        parts.append(f"<p class='note'>{len(skipped)} run folder(s) skipped:</p><ul>{items}</ul>")
    parts.append("<h2>Figure 1. Pareto fronts</h2>")
    has_videos = bool(summary.get("videos"))
    parts.append(
        f"<p class='note'>Final sets on {summary.get('returns', 'training')} returns, "
        f"{FRONT_SOURCE}, over the reference front (grey: the non-dominated union of every "
        "run's final set). Hover a point for its algorithm, trial, policy (the row of the "
        "run's front.csv) and returns; with three or more objectives every pair of objectives "
        "has a panel, and a point is the same policy in each."
        + (
            " Ringed points have a video (the best policy on each objective and the knee, "
            "the policy nearest the ideal point once the final set is scaled to [0, 1]): click "
            "one to play it."
            if has_videos
            else ""
        )
        + " Below each, the static figure; click it for its SVG.</p>"
    )
    for env, stem in figures["fronts"].items():
        parts.append(f"<h3>{html.escape(env)}</h3>")
        parts.append(interactive.get(env, ""))
        parts.append(_videos_html(env, summary))
        parts.append(_figure_html(stem, env))
    parts.append("<h2>Figure 2. Evolution of the indicators</h2>")
    if summary.get("hv_normalisation", {}).get("method") == "bounds":
        hv_text = (
            "HV normalised per environment to the best and worst values of the final fronts, "
            "reference point 1.1 (higher is better)"
        )
    else:
        hv_text = "HV normalised to the reference front's ideal and nadir (higher is better)"
    parts.append(
        f"<p class='note'>Training returns (the search's own estimates at every generation). "
        f"Line: {CENTRE} per {x_axis}; band: {BAND}, which stays inside each indicator's "
        f"range. {hv_text}; IGD+ and GD+ in reward units against the reference front of the "
        "final fronts on training returns (lower is better).</p>"
    )
    parts += [_figure_html(stem, env, wide=True) for env, stem in figures["evolution"].items()]
    parts += _efficiency_html(summary)
    parts.append("<h2>Table 1. Final indicators</h2>")
    parts.append(
        f"<p class='note'>{html.escape(caption or '')} "
        "Mean ± standard deviation over trials of each run's final set, both to the same "
        "decimals, enough for four significant digits of the largest mean of each indicator on "
        "each environment. "
        "Bold: best; grey: second best. Arrows, in every other algorithm's cell: "
        f"{html.escape(display_name(summary['reference_algorithm']))} significantly "
        f"better (↑), worse (↓) or not different (↔), two-sided Wilcoxon rank-sum test, "
        f"α = {alpha}; none where a cell has fewer than two trials.</p>"
    )
    if summary["reference_algorithm"] not in summary["algorithms"]:
        reference = html.escape(display_name(summary["reference_algorithm"]))
        parts.append(f"<p class='note'>No {reference} runs: no arrows.</p>")
    parts.append(table_html(summary))
    parts.append("<h2>Figure 3. Ranks, Friedman test and critical differences</h2>")
    parts.append(
        "<p class='note'>Average rank over environments (1 = best) on the per-environment means; "
        "Overall pools every environment × indicator block. Friedman χ² with tie correction; "
        f"Nemenyi critical difference at α = {alpha}. In the diagrams, algorithms joined by a "
        "bar are not significantly different.</p>"
    )
    parts.append(ranks_html(summary))
    parts += [
        _figure_html(stem, INDICATOR_LABELS.get(name, "Overall"))
        for name, stem in figures["cd"].items()
    ]
    parts.append(utility_html(summary))
    links = [
        "summary.json",
        "final_indicators.csv",
        "indicators.csv",
        "table.md",
        "table.tex",
        "table.csv",
        "sample_efficiency.csv",
        "ranks.md",
        *(UTILITY_FILES if summary.get("utility") else ()),
    ]
    links += [
        entry["index"] for per in summary.get("videos", {}).values() for entry in per.values()
    ]
    links += [f"reference_fronts/{safe_name(e)}.csv" for e in summary["environments"]]
    parts.append("<h2>Files</h2><ul>")
    parts += [f"<li><a href='{html.escape(p)}'>{html.escape(p)}</a></li>" for p in links]
    parts.append("</ul></body></html>")
    path = out_dir / "index.html"
    path.write_text("\n".join(parts) + "\n", encoding="utf-8")
    return path
