"""The interactive fronts of ``index.html``, drawn by plotly.

One view per environment: a scatter for two objectives, a scatter-plot matrix of every pair
(linked: a point is the same policy in every panel) for three or four. Hovering a point shows
its algorithm, trial, policy index (the row of ``front.csv``) and returns; clicking a point
that has a video plays it beside the plot. plotly's JavaScript is written beside the page
(``plotly.min.js``), so the page needs no network.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from ..plots import algorithm_styles_web, display_name
from ..statistics import order_algorithms

PLOTLY_JS = "plotly.min.js"
REFERENCE_COLOUR = "#bbbbbb"


def write_plotly_js(out_dir: Path) -> str:
    """Write plotly's JavaScript bundle into the report; its path relative to ``out_dir``."""
    from plotly.offline import get_plotlyjs

    (out_dir / PLOTLY_JS).write_text(get_plotlyjs(), encoding="utf-8")
    return PLOTLY_JS


def _returns_text(names: list[str], point: np.ndarray) -> str:
    return "<br>".join(f"{html.escape(n)} = {v:.6g}" for n, v in zip(names, point, strict=True))


def _caption(algorithm: str, trial: str, policy: int, video: dict, names: list[str]) -> str:
    returns = ", ".join(f"{n} {v:.4g}" for n, v in zip(names, video["returns"], strict=True))
    roles = ", ".join(video.get("roles", []))
    return (
        f"{display_name(algorithm)}, trial {trial}, policy {policy}"
        + (f" ({roles})" if roles else "")
        + f": episode returns {returns}"
    )


def front_figure(
    title: str,
    fronts: dict[str, tuple[str, np.ndarray]],
    reference: np.ndarray,
    names: list[str],
    videos: dict | None = None,
    policies: dict[str, np.ndarray] | None = None,
):
    """The plotly figure of one environment's final sets (the best trial of each algorithm).

    ``fronts``: algorithm -> (trial, final set); ``policies``: algorithm -> the row of
    ``front.csv`` behind each point (default: the point's own index); ``videos``: algorithm ->
    {"videos": {policy (str): {"file", "returns", "roles"}}}. Each point's ``customdata`` is
    [algorithm, trial, policy, returns, video file or "", hover hint, caption].
    """
    import plotly.graph_objects as go

    videos = videos or {}
    algorithms = order_algorithms(fronts)
    styles = algorithm_styles_web(algorithms)
    m = len(names)
    traces = []

    def trace(points, name, customdata, marker, hover):
        points = np.asarray(points, dtype=float)
        common = dict(name=name, customdata=customdata, marker=marker, showlegend=True)
        if hover:
            common["hovertemplate"] = hover
        else:
            common["hoverinfo"] = "skip"
        if m == 2:
            return go.Scatter(x=points[:, 0], y=points[:, 1], mode="markers", **common)
        dimensions = [dict(label=n, values=points[:, k]) for k, n in enumerate(names)]
        return go.Splom(dimensions=dimensions, **common)

    traces.append(
        trace(reference, "reference front", None, dict(color=REFERENCE_COLOUR, size=5), None)
    )
    hover = (
        "<b>%{customdata[0]}</b>, trial %{customdata[1]}, policy %{customdata[2]}"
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
                    _returns_text(names, point),
                    video["file"] if video else "",
                    "click: play its video" if video else "",
                    _caption(algorithm, trial, i, video, names) if video else "",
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
        traces.append(trace(front, display_name(algorithm), customdata, marker, hover))
    figure = go.Figure(traces)
    side = 640 if m == 2 else 250 * (m - 1) + 120
    figure.update_layout(
        title=title,
        width=side,
        height=480 if m == 2 else side,
        hovermode="closest",
        margin=dict(l=60, r=20, t=60, b=50),
        # two objectives: under the plot; a matrix: in its empty upper triangle
        legend=dict(orientation="h", y=-0.15)
        if m == 2
        else dict(orientation="v", x=0.98, y=0.98, xanchor="right", yanchor="top"),
        template="plotly_white",
    )
    if m == 2:
        figure.update_xaxes(title_text=names[0])
        figure.update_yaxes(title_text=names[1])
    else:
        figure.update_traces(
            diagonal_visible=False, showupperhalf=False, selector=dict(type="splom")
        )
    return figure


_CLICK_SCRIPT = """
var plot = document.getElementById('{plot_id}');
plot.on('plotly_click', function (event) {
  var point = event.points[0];
  var data = point.data.customdata;
  var row = data ? data[point.pointNumber] : null;
  if (!row || !row[4]) { return; }
  var video = document.getElementById(%(video)s);
  video.src = row[4];
  video.style.display = 'block';
  document.getElementById(%(caption)s).textContent = row[6];
  var playing = video.play();
  if (playing) { playing.catch(function () {}); }
});
"""


def front_html(
    key: str,
    title: str,
    fronts: dict[str, tuple[str, np.ndarray]],
    policies: dict[str, np.ndarray],
    reference: np.ndarray,
    names: list[str],
    videos: dict | None = None,
) -> str:
    """The interactive front of one environment, with its video player where it has videos."""
    figure = front_figure(title, fronts, reference, names, videos, policies)
    video_id, caption_id = f"video-{key}", f"caption-{key}"
    script = _CLICK_SCRIPT % {"video": json.dumps(video_id), "caption": json.dumps(caption_id)}
    plot = figure.to_html(
        full_html=False,
        include_plotlyjs=False,
        div_id=f"front-{key}",
        post_script=script if videos else None,
        config={"displaylogo": False},
    )
    parts = [f"<div class='front-row'><div class='front-plot'>{plot}</div>"]
    if videos:
        parts.append(
            f"<aside class='player'><video id='{video_id}' controls muted loop playsinline "
            "preload='none' width='320' height='240'></video>"
            f"<p id='{caption_id}' class='note'>Click a ringed point to play its video "
            "(the rendered episode's returns are given here).</p></aside>"
        )
    parts.append("</div>")
    return "".join(parts)
