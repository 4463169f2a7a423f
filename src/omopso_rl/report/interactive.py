"""The interactive fronts of ``index.html``, drawn by plotly.

One view per environment: a scatter for two objectives, a scatter-plot matrix of every pair
(linked: a point is the same policy in every panel) for three or four. Hovering a point shows
its algorithm, trial, policy index (the row of ``front.csv``) and returns; clicking a point
that has a video plays it beside the plot. plotly's JavaScript is written beside the page
(``plotly.min.js``), so the page needs no network. Every panel is an SVG scatter (no WebGL,
which phones and some machines lack); the panels of a matrix are linked by a script: a box or
lasso selection in one selects the same policies in all. The plots take the width of the page.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from ..algorithms.names import display_name
from ..analysis.plots import algorithm_styles_web
from ..analysis.summary import order_algorithms
from .format import returns_decimals

EMPTY_CAPTION = (
    "Click a ringed point to play its video (the returns of the rendered episode are given "
    "here); other points have none."
)

PLOTLY_JS = "plotly.min.js"
SHORT_CLIP_SECONDS = 3.0
REFERENCE_COLOUR = "#555555"
REFERENCE_MARKER = dict(
    color="rgba(85,85,85,0.35)",
    size=7,
    symbol="circle-open",
    line=dict(width=1.5, color=REFERENCE_COLOUR),
)


def write_plotly_js(out_dir: Path) -> str:
    """Write plotly's JavaScript bundle into the report; its path relative to ``out_dir``."""
    (out_dir / PLOTLY_JS).write_text(get_plotlyjs(), encoding="utf-8")
    return PLOTLY_JS


def _returns_text(names: list[str], point: np.ndarray, decimals: list[int]) -> str:
    return "<br>".join(
        f"{html.escape(n)} = {v:.{d}f}" for n, v, d in zip(names, point, decimals, strict=True)
    )


def clip_note(video: dict) -> str:
    """How long a clip plays and why it is short: the episode ended (the body fell or left its
    healthy range) or reached the episode cap."""
    seconds = video.get("seconds")
    if seconds is None:
        return ""
    steps = video.get("steps")
    steps = int(sum(steps)) if isinstance(steps, (list, tuple)) else steps
    cap = video.get("max_episode_steps")
    note = f"{seconds:.2f} s clip of {steps} steps, looped"
    if seconds < SHORT_CLIP_SECONDS:
        if cap is not None and steps is not None and steps >= cap:
            note += f" (the episode cap of {cap} steps)"
        else:
            note += " (the episode ended there: the body fell or left its healthy range)"
    return note


def caption(
    algorithm: str, trial: str, policy: int, video: dict, names: list[str], decimals: list[int]
) -> str:
    """The text under the player: which policy, why it has a video, its rendered returns."""
    returns = ", ".join(
        f"{n} {v:.{d}f}" for n, v, d in zip(names, video["returns"], decimals, strict=True)
    )
    roles = ", ".join(video.get("roles", []))
    note = clip_note(video)
    return (
        f"{display_name(algorithm)}, trial {trial}, policy {policy}"
        + (f" ({roles})" if roles else "")
        + f": returns of this rendered episode {returns}"
        + (f"; {note}" if note else "")
        + ". (The point shows the mean over the held-out episodes.)"
    )


def front_figure(
    title: str,
    fronts: dict[str, tuple[str, np.ndarray]],
    reference: np.ndarray,
    names: list[str],
    videos: dict | None = None,
    policies: dict[str, np.ndarray] | None = None,
    returns_label: str = "held-out mean",
):
    """The plotly figure of one environment's final sets (the best trial of each algorithm).

    ``fronts``: algorithm -> (trial, final set); ``policies``: algorithm -> the row of
    ``front.csv`` behind each point (default: the point's own index); ``videos``: algorithm ->
    {"videos": {policy (str): {"file", "returns", "roles"}}}. Each point's ``customdata`` is
    [algorithm, trial, policy, returns, video file or "", hover hint, caption].
    """
    videos = videos or {}
    algorithms = order_algorithms(fronts)
    styles = algorithm_styles_web(algorithms)
    m = len(names)
    decimals = returns_decimals(reference)
    pairs = [(i, j) for j in range(1, m) for i in range(j)]  # (x objective, y objective)
    cells = {(i, j): (j, i + 1) for i, j in pairs}  # lower triangle: row j, column i + 1
    figure = go.Figure() if m == 2 else make_subplots(rows=m - 1, cols=m - 1)

    def add(points, name, customdata, marker, hover):
        points = np.asarray(points, dtype=float)
        for n, (i, j) in enumerate(pairs):
            common = dict(
                name=name,
                legendgroup=name,
                customdata=customdata,
                marker=marker,
                showlegend=n == 0,
                mode="markers",
            )
            if hover:
                common["hovertemplate"] = hover
            else:
                common["hoverinfo"] = "skip"
            scatter = go.Scatter(x=points[:, i], y=points[:, j], **common)
            if m == 2:
                figure.add_trace(scatter)
            else:
                row, col = cells[(i, j)]
                figure.add_trace(scatter, row=row, col=col)
                figure.update_xaxes(title_text=names[i], row=j, col=i + 1)
                figure.update_yaxes(title_text=names[j], row=j, col=i + 1)

    add(reference, "reference front", None, REFERENCE_MARKER, None)
    hover = (
        "<b>%{customdata[0]}</b>, trial %{customdata[1]}, policy %{customdata[2]}"
        f"<br>{html.escape(returns_label)} returns:"
        "<br>%{customdata[3]}<extra>%{customdata[5]}</extra>"
    )
    for algorithm in algorithms:
        trial, front = fronts[algorithm]
        front = np.asarray(front, dtype=float)
        known = videos.get(algorithm, {}).get("videos", {})
        rows = (policies or {}).get(algorithm)
        rows = np.arange(len(front)) if rows is None else np.asarray(rows)
        customdata, sizes, widths = [], [], []
        for point, row in zip(front, rows, strict=True):
            i = int(row)
            video = known.get(str(i))
            customdata.append(
                [
                    display_name(algorithm),
                    str(trial),
                    i,
                    _returns_text(names, point, decimals),
                    video["file"] if video else "",
                    "click: play its video" if video else "",
                    caption(algorithm, trial, i, video, names, decimals) if video else "",
                ]
            )
            sizes.append(12 if video else 8)
            widths.append(2.5 if video else 0.5)
        style = styles[algorithm]
        marker = dict(
            color=style["color"],
            symbol=style["symbol"],
            size=sizes,
            line=dict(color="#000000", width=widths),
        )
        add(front, display_name(algorithm), customdata, marker, hover)
    figure.update_layout(
        title=dict(text=title, font=dict(size=14)),
        autosize=True,
        height=plot_height(m),
        hovermode="closest",
        dragmode="select" if m > 2 else "zoom",
        margin=dict(l=55, r=10, t=50, b=40),
        legend=dict(orientation="h", yanchor="top", y=-0.12 if m == 2 else -0.08),
        template="plotly_white",
    )
    if m == 2:
        figure.update_xaxes(title_text=names[0])
        figure.update_yaxes(title_text=names[1])
    return figure


def plot_height(m: int) -> int:
    """Pixels: a scatter for two objectives, a square-ish matrix for more (under its legend)."""
    return 520 if m == 2 else 260 * (m - 1) + 160


_CLICK_SCRIPT = """
var plot = document.getElementById('{plot_id}');
plot.on('plotly_click', function (event) {
  var point = event.points[0];
  var data = point.data.customdata;
  var row = data ? data[point.pointNumber] : null;
  omopsoPlay(%(key)s, row && row[4] ? row[4] : '', row && row[4] ? row[6] : '');
});
"""

# A box or lasso selection in one panel of a matrix selects the same points in every panel
# (each algorithm is one trace per panel, its points in the same order).
_LINK_SCRIPT = """
var plot = document.getElementById('{plot_id}');
plot.on('plotly_selected', function (event) {
  var chosen = {};
  (event ? event.points : []).forEach(function (p) {
    var name = p.data.name;
    chosen[name] = chosen[name] || {};
    chosen[name][p.pointIndex] = true;
  });
  var update = plot.data.map(function (trace) {
    if (!event) { return null; }
    var picked = chosen[trace.name] || {};
    return Object.keys(picked).map(Number);
  });
  Plotly.restyle(plot, {selectedpoints: update});
});
plot.on('plotly_deselect', function () {
  Plotly.restyle(plot, {selectedpoints: plot.data.map(function () { return null; })});
});
"""

# The page's one player per environment: a click on a point or on a link of the videos
# table plays that video; a point without a video clears the player.
PLAYER_SCRIPT = """
function omopsoPlay(key, file, text) {
  var video = document.getElementById('video-' + key);
  var caption = document.getElementById('caption-' + key);
  if (!video || !caption) { return false; }
  if (!file) {
    video.pause();
    video.removeAttribute('src');
    video.load();
    video.style.display = 'none';
    caption.textContent = caption.getAttribute('data-empty');
    return false;
  }
  video.src = file;
  video.style.display = 'block';
  caption.textContent = text;
  var playing = video.play();
  if (playing) { playing.catch(function () {}); }
  return false;
}
"""


def front_html(
    key: str,
    title: str,
    fronts: dict[str, tuple[str, np.ndarray]],
    policies: dict[str, np.ndarray],
    reference: np.ndarray,
    names: list[str],
    videos: dict | None = None,
    returns_label: str = "held-out mean",
) -> str:
    """The interactive front of one environment, with its video player where it has videos."""
    figure = front_figure(title, fronts, reference, names, videos, policies, returns_label)
    # the title above the plot, in the page: on a phone plotly's would run under its toolbar
    figure.update_layout(title=None, margin=dict(t=35))
    video_id, caption_id = f"video-{key}", f"caption-{key}"
    scripts = [_CLICK_SCRIPT % {"key": json.dumps(key)}] if videos else []
    if len(names) > 2:
        scripts.append(_LINK_SCRIPT)
    plot = figure.to_html(
        full_html=False,
        include_plotlyjs=False,
        div_id=f"front-{key}",
        post_script="".join(scripts) or None,
        config={"displaylogo": False, "responsive": True},
        default_width="100%",
        default_height=f"{plot_height(len(names))}px",
    )
    parts = [
        f"<div class='front-row'><div class='front-plot'><p class='plot-title'>"
        f"{html.escape(title)}</p>{plot}</div>"
    ]
    if videos:
        parts.append(
            f"<aside class='player'><video id='{video_id}' controls muted loop playsinline "
            "preload='none' width='320' height='240'></video>"
            f"<p id='{caption_id}' class='note' data-empty='{EMPTY_CAPTION}'>{EMPTY_CAPTION}"
            "</p></aside>"
        )
    parts.append("</div>")
    return "".join(parts)
