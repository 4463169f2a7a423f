"""The sensitivity figures: per problem, μ* against σ (Morris) and the indices as bars.

Each is drawn for both responses (HV, IGD+) side by side and written as PNG and SVG under
``figures/`` (:func:`~omopso_rl.analysis.plots.save_figure`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..algorithms.names import DISPLAY_NAMES, display_name
from ..analysis.plots import algorithm_colour, new_figure, save_figure
from ..report.loading import safe_name
from .analysis import RESPONSES
from .file import Sensitivity

RESPONSE_NAMES = {"hv": "HV", "igd_plus": "IGD+"}


def figure_title(problem: str, response: str, index: str) -> str:
    """A sensitivity panel's title: what the bars or points measure (how much each parameter
    moves the response), not how good a setting is."""
    return f"{problem}\nsensitivity of {RESPONSE_NAMES[response]} to each parameter ({index})"


# Where a label may go, as (dx, dy) in points from its point and its alignment, nearest first.
_LABEL_SPOTS = (
    (3, 3, "left"),
    (3, -10, "left"),
    (-3, 3, "right"),
    (-3, -10, "right"),
    (3, 12, "left"),
    (-3, 12, "right"),
    (3, -19, "left"),
    (-3, -19, "right"),
)


def label_places(
    points: list[tuple[float, float]],
    texts: list[str],
    limits: tuple[float, float, float, float],
    size_pt: tuple[float, float],
) -> list[tuple[int, int, str]]:
    """An offset and alignment for each point's label such that no two labels overlap where
    one of :data:`_LABEL_SPOTS` allows it (else the nearest spot). ``limits``: the axes'
    (x0, x1, y0, y1); ``size_pt``: the axes' width and height in points; 7-point text."""
    x0, x1, y0, y1 = limits
    sx, sy = size_pt[0] / max(x1 - x0, 1e-12), size_pt[1] / max(y1 - y0, 1e-12)
    boxes: list[tuple[float, float, float, float]] = []  # placed labels, in points
    places = []
    for (x, y), text in zip(points, texts, strict=True):
        px, py, width = (x - x0) * sx, (y - y0) * sy, 4.0 * len(text)
        choice = _LABEL_SPOTS[0]
        for spot in _LABEL_SPOTS:
            dx, dy, align = spot
            left = px + dx if align == "left" else px + dx - width
            box = (left, py + dy, left + width, py + dy + 8)
            inside = box[0] >= 0 and box[2] <= size_pt[0] and box[1] >= 0 and box[3] <= size_pt[1]
            clear = all(
                box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1] for b in boxes
            )
            if inside and clear:
                choice = spot
                break
        dx, dy, align = choice
        left = px + dx if align == "left" else px + dx - width
        boxes.append((left, py + dy, left + width, py + dy + 8))
        places.append(choice)
    return places


def _colour(algorithm: str):
    known = list(DISPLAY_NAMES)
    index = known.index(algorithm) if algorithm in known else len(known)
    return algorithm_colour(index)


def _select(rows: list[dict], problem: str, response: str, algorithm: str) -> list[dict]:
    return [
        r
        for r in rows
        if r["problem"] == problem and r["response"] == response and r["algorithm"] == algorithm
    ]


def draw_figures(sensitivity: Sensitivity, rows: list[dict], folder: Path) -> dict:
    """Per problem: μ*–σ (Morris) and bars with intervals; returns kind -> problem -> stem."""
    folder.mkdir(parents=True, exist_ok=True)
    figures: dict[str, dict[str, str]] = {"bars": {}}
    if sensitivity.method == "morris":
        figures["mu_sigma"] = {}
    for problem in sensitivity.problems:
        if not any(r["problem"] == problem for r in rows):
            continue
        stem = safe_name(problem)
        if sensitivity.method == "morris":
            fig, axes = new_figure(1, len(RESPONSES), figsize=(11, 4.6), squeeze=False)
            for ax, response in zip(axes[0], RESPONSES, strict=True):
                points = []
                for algorithm in sensitivity.algorithms:
                    selected = _select(rows, problem, response, algorithm)
                    x = [r["mu_star"] for r in selected]
                    y = [r["sigma"] for r in selected]
                    ax.scatter(x, y, color=_colour(algorithm), label=display_name(algorithm))
                    _noise_line(ax, selected, algorithm)
                    points += selected
                top = max(
                    [
                        r["mu_star"]
                        for r in rows
                        if r["problem"] == problem and r["response"] == response
                    ]
                    + [1e-12]
                )
                ax.plot([0, top], [0, top], color="#bbb", lw=0.8, ls="--", zorder=0)
                points.sort(key=lambda r: -r["mu_star"])
                # every label once, placed clear of the others (points of any algorithm)
                ax.set_xlim(left=0)
                ax.set_ylim(bottom=0)
                ax.autoscale_view()
                box = ax.get_position()
                size = (box.width * fig.get_figwidth() * 72, box.height * fig.get_figheight() * 72)
                xy = [(r["mu_star"], r["sigma"]) for r in points]
                texts = [r["parameter"] for r in points]
                places = label_places(xy, texts, (*ax.get_xlim(), *ax.get_ylim()), size)
                for r, (dx, dy, align) in zip(points, places, strict=True):
                    ax.annotate(
                        r["parameter"],
                        (r["mu_star"], r["sigma"]),
                        fontsize=7,
                        xytext=(dx, dy),
                        textcoords="offset points",
                        ha=align,
                    )
                ax.set_xlabel("μ* (mean |elementary effect|)")
                ax.set_ylabel("σ (std of elementary effects)")
                ax.set_title(figure_title(problem, response, "Morris μ*, σ"), fontsize=10)
                ax.set_xlim(left=0)
                ax.set_ylim(bottom=0)
            handles, labels = axes[0][0].get_legend_handles_labels()
            fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
            fig.tight_layout(rect=(0, 0.12, 1, 1))  # the legend under the panels, clear of labels
            save_figure(fig, folder / f"mu_sigma_{stem}")
            figures["mu_sigma"][problem] = f"figures/mu_sigma_{stem}"
        fig = _bars(sensitivity, rows, problem)
        save_figure(fig, folder / f"bars_{stem}")
        figures["bars"][problem] = f"figures/bars_{stem}"
    return figures


def _noise_line(ax, selected: list[dict], algorithm: str) -> None:
    """A dashed vertical line at the algorithm's noise floor (where there is one)."""
    floor = selected[0].get("noise_floor") if selected else None
    if floor is not None and math.isfinite(floor):
        label = f"{display_name(algorithm)} noise floor (μ* of seed noise alone)"
        ax.axvline(floor, color=_colour(algorithm), ls=":", lw=1.2, label=label)


def _bars(sensitivity: Sensitivity, rows: list[dict], problem: str) -> Figure:
    names = sensitivity.names
    if sensitivity.method == "morris":
        series = [("mu_star", "mu_star_conf", "μ*", 1.0)]
    else:
        series = [("S1", "S1_conf", "S1", 1.0), ("ST", "ST_conf", "ST", 0.45)]
    groups = [(a, s) for a in sensitivity.algorithms for s in series]
    height = 0.8 / len(groups)
    fig, axes = new_figure(
        1, len(RESPONSES), figsize=(11, 0.3 * len(names) * len(groups) + 1.6), squeeze=False
    )
    for ax, response in zip(axes[0], RESPONSES, strict=True):
        for g, (algorithm, (value, conf, label, alpha)) in enumerate(groups):
            by_name = {r["parameter"]: r for r in _select(rows, problem, response, algorithm)}
            y = np.arange(len(names)) + (g - (len(groups) - 1) / 2) * height
            x = [by_name[n][value] if n in by_name else np.nan for n in names]
            err = [by_name[n][conf] if n in by_name else np.nan for n in names]
            ax.barh(
                y,
                x,
                height=height,
                xerr=err,
                color=_colour(algorithm),
                alpha=alpha,
                ecolor="#333",
                capsize=2,
                label=f"{display_name(algorithm)} {label}",
            )
        if sensitivity.method == "morris":
            for algorithm in sensitivity.algorithms:
                _noise_line(ax, _select(rows, problem, response, algorithm), algorithm)
        ax.set_yticks(np.arange(len(names)), names, fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0, color="#999", lw=0.8)
        index = "μ*" if sensitivity.method == "morris" else "S1, ST"
        ax.set_xlabel(f"{index} with 95 % confidence interval")
        ax.set_title(figure_title(problem, response, index), fontsize=10)
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig
