"""Figures: one run's front, and the report's fronts, indicator evolution and CD diagrams.

Every figure is a matplotlib ``Figure`` of its own, not pyplot's: importing this module chooses
no backend, and drawing needs no display and keeps no figure open. Drawing happens when a figure
is written (:func:`save_figure`), by the renderer of the file's format (Agg for PNG, matplotlib's
SVG renderer for SVG), as PNG and SVG when the path given has no suffix, or in the one format its
suffix names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..algorithms.names import DISPLAY_NAMES, display_name
from .indicators import INDICATOR_LABELS

FIGURE_FORMATS: tuple[str, ...] = ("png", "svg")
SVG_HASH_SALT = "omopso-rl"


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _algorithm_style(algorithms: Sequence[str]) -> dict[str, dict]:
    """One colour and marker per algorithm, stable across every figure of a report."""
    known = list(DISPLAY_NAMES)
    order = [a for a in known if a in algorithms] + sorted(a for a in algorithms if a not in known)
    styles = {}
    for a in algorithms:
        i = known.index(a) if a in known else len(known) + order.index(a)
        styles[a] = {"color": algorithm_colour(i), "marker": _MARKERS[i % len(_MARKERS)]}
    return styles


def algorithm_colour(i: int) -> tuple:
    """The colour of the ``i``-th algorithm: tab10's ten, then Dark2's eight (the panel's
    algorithms beyond the first ten keep colours of their own)."""
    if i < 10:
        return matplotlib.colormaps["tab10"](i)
    return matplotlib.colormaps["Dark2"]((i - 10) % 8)


_PLOTLY_SYMBOLS = {
    "o": "circle",
    "s": "square",
    "^": "triangle-up",
    "D": "diamond",
    "v": "triangle-down",
    "P": "cross",
    "X": "x",
    "*": "star",
}


def algorithm_styles_web(algorithms: Sequence[str]) -> dict[str, dict[str, str]]:
    """The static figures' colour (hex) and marker (a plotly symbol) of each algorithm."""
    return {
        a: {"color": to_hex(s["color"]), "symbol": _PLOTLY_SYMBOLS[s["marker"]]}
        for a, s in _algorithm_style(algorithms).items()
    }


def new_figure(
    rows: int = 1, cols: int = 1, figsize: tuple[float, float] | None = None, squeeze: bool = True
) -> tuple[Figure, Any]:
    """A figure and its ``rows`` x ``cols`` axes (as :func:`matplotlib.pyplot.subplots` gives
    them), outside pyplot: no backend is chosen and nothing keeps the figure once written."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, squeeze=squeeze)


def save_figure(fig: Figure, path: str | Path) -> list[Path]:
    """Write ``fig`` as PNG and SVG (``path`` without suffix) or in the suffix's format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lstrip(".").lower() in FIGURE_FORMATS:
        targets = [path]
    else:
        targets = [path.with_name(f"{path.name}.{fmt}") for fmt in FIGURE_FORMATS]
    for target in targets:
        if target.suffix.lower() == ".svg":
            # the same figure gives the same bytes: no date, and clip-path ids hashed from a
            # fixed salt instead of a random one
            with matplotlib.rc_context({"svg.hashsalt": SVG_HASH_SALT}):
                fig.savefig(target, dpi=120, bbox_inches="tight", metadata={"Date": None})
        else:
            fig.savefig(target, dpi=120, bbox_inches="tight")
    return targets


# The reference front: rings that the algorithms' markers sit in, visible around them.
REFERENCE_STYLE = {
    "marker": "o",
    "s": 60,
    "facecolors": "none",
    "edgecolors": "0.3",
    "linewidths": 1.0,
    "alpha": 0.9,
}


def _scatter_matrix(
    axes: np.ndarray,
    fronts: Mapping[str, np.ndarray],
    objective_names: Sequence[str],
    styles: Mapping[str, dict],
) -> None:
    """Every objective pair once: panel (r, c) plots objective r + 1 against objective c."""
    m = len(objective_names)
    for row in range(m - 1):
        for col in range(m - 1):
            ax = axes[row, col]
            if col > row:
                ax.set_axis_off()
                continue
            x, y = col, row + 1
            for label, front in fronts.items():
                style = {"s": 12, "alpha": 0.75, **styles[label]}
                ax.scatter(front[:, x], front[:, y], label=label, **style)
            ax.set_xlabel(objective_names[x], fontsize=9)
            ax.set_ylabel(objective_names[y], fontsize=9)
            ax.tick_params(labelsize=8)
            ax.grid(alpha=0.3)


def _front_axes(
    fronts: Mapping[str, np.ndarray],
    objective_names: Sequence[str],
    title: str | None,
    styles: Mapping[str, dict],
    legend: bool,
) -> Figure:
    """A scatter (2 objectives) or a pairwise scatter matrix (3 or more) of one or more fronts."""
    m = len(objective_names)
    if m < 2:
        raise ValueError(f"a front needs at least 2 objectives, got {m}")
    if m == 2:
        fig, ax = new_figure(figsize=(7.0 if legend else 5.5, 4.5))
        for label, front in fronts.items():
            style = {"s": 18, "alpha": 0.8, **styles[label]}
            ax.scatter(front[:, 0], front[:, 1], label=label, **style)
        ax.set_xlabel(objective_names[0])
        ax.set_ylabel(objective_names[1])
        ax.grid(alpha=0.3)
        if legend and fronts:
            ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=9, frameon=False)
        if title:
            ax.set_title(title)
        fig.tight_layout()
        return fig
    size = 2.6 * (m - 1) + 0.6
    fig, axes = new_figure(m - 1, m - 1, figsize=(size, size), squeeze=False)
    _scatter_matrix(axes, fronts, objective_names, styles)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if legend and handles:  # in the empty upper triangle, clear of the title
        axes[0, m - 2].legend(handles, labels, loc="center", fontsize=9, frameon=False)
    return fig


def plot_front(
    front: np.ndarray,
    objective_names: Sequence[str],
    path: str | Path,
    title: str | None = None,
) -> list[Path]:
    """Draw one run's front (reward units): a scatter for 2 objectives, a scatter matrix for more.

    ``path`` with a ``.png`` or ``.svg`` suffix writes that file; without a suffix both formats.
    Returns the files written.
    """
    front = np.atleast_2d(np.asarray(front, dtype=float))
    names = list(objective_names)
    if front.size and front.shape[1] != len(names):
        raise ValueError(f"front has {front.shape[1]} objectives but {len(names)} names were given")
    if front.size == 0:
        front = np.empty((0, len(names)))
    style = {"front": {"color": algorithm_colour(0), "marker": "o"}}
    fig = _front_axes({"front": front}, names, title, style, legend=False)
    return save_figure(fig, path)


def plot_fronts_overlay(
    fronts: Mapping[str, np.ndarray],
    objective_names: Sequence[str],
    path: str | Path,
    title: str | None = None,
    reference_front: np.ndarray | None = None,
) -> list[Path]:
    """Fronts of several algorithms on one environment, overlaid (keys: algorithm ids).

    The reference front, if given, is drawn underneath as dark grey rings.
    """
    styles = _algorithm_style(list(fronts))
    labelled = {
        display_name(a): np.atleast_2d(np.asarray(f, dtype=float)) for a, f in fronts.items()
    }
    labelled_styles = {display_name(a): s for a, s in styles.items()}
    if reference_front is not None and len(reference_front):
        labelled = {"reference front": np.asarray(reference_front, dtype=float), **labelled}
        labelled_styles["reference front"] = REFERENCE_STYLE
    fig = _front_axes(labelled, list(objective_names), title, labelled_styles, legend=True)
    return save_figure(fig, path)


SPARSE_CURVE = 5
"""An evolution curve of at most this many points is drawn with a marker at each."""


def plot_indicator_evolution(
    curves: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]],
    path: str | Path,
    xlabel: str = "generation",
    title: str | None = None,
) -> list[Path]:
    """One panel per indicator: each algorithm's curve per generation with a band around it.

    ``curves`` maps an indicator name to {algorithm id: (x, centre, low, high)} of equal
    lengths; the band is drawn from ``low`` to ``high`` (the report passes the median and the
    interquartile range across trials). A curve of at most ``SPARSE_CURVE`` points marks each.
    """
    algorithms = list(dict.fromkeys(a for per in curves.values() for a in per))
    styles = _algorithm_style(algorithms)
    n = max(len(curves), 1)
    fig, axes = new_figure(1, n, figsize=(4.6 * n, 3.8), squeeze=False)
    for ax, (indicator, per_algorithm) in zip(axes[0], curves.items(), strict=False):
        for algorithm, (x, centre, low, high) in per_algorithm.items():
            x, centre, low, high = (np.asarray(v, dtype=float) for v in (x, centre, low, high))
            color = styles[algorithm]["color"]
            # A curve of a few measurements (PGMORL's rounds) marks them: the line between
            # them is drawn, not measured.
            marker = "o" if len(x) <= SPARSE_CURVE else None
            ax.plot(x, centre, color=color, label=display_name(algorithm), lw=1.6, marker=marker)
            ax.fill_between(x, low, high, color=color, alpha=0.12, lw=0)
        ax.set_xlabel(xlabel)
        if xlabel == "generation":
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel(INDICATOR_LABELS.get(indicator, indicator))
        ax.set_title(INDICATOR_LABELS.get(indicator, indicator), fontsize=10)
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(
            handles,
            labels,
            loc="lower center",
            ncol=len(handles),
            fontsize=9,
            frameon=False,
            bbox_to_anchor=(0.5, -0.08),
        )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_critical_difference(
    average_ranks: Mapping[str, float],
    critical_difference: float | None,
    path: str | Path,
    title: str | None = None,
) -> list[Path]:
    """Demšar's critical-difference diagram: average ranks on an axis (1 = best, at the left),
    algorithms whose ranks differ by less than the CD joined by a thick bar."""
    items = sorted(average_ranks.items(), key=lambda kv: kv[1])
    k = len(items)
    names = [display_name(a) for a, _ in items]
    ranks = np.array([r for _, r in items], dtype=float)
    low, high = 1, max(k, 2)
    half = (k + 1) // 2
    fig_height = 1.6 + 0.32 * max(half, k - half)
    fig, ax = new_figure(figsize=(7.0, fig_height))
    right = high + 0.6
    if critical_difference is not None and np.isfinite(critical_difference):
        right = max(right, low + critical_difference + 0.1)
    ax.set_xlim(low - 0.6, right)
    axis_y = 0.0
    ax.hlines(axis_y, low, high, color="black", lw=1)
    for tick in range(low, high + 1):
        ax.vlines(tick, axis_y, axis_y + 0.08, color="black", lw=1)
        ax.text(tick, axis_y + 0.12, str(tick), ha="center", va="bottom", fontsize=9)
    # Names: the better half to the left, the worse half to the right, with elbow lines.
    for i, (name, rank) in enumerate(zip(names, ranks, strict=True)):
        left = i < half
        row = i if left else k - 1 - i
        y = axis_y - 0.35 - 0.3 * row
        x_end = low - 0.5 if left else high + 0.5
        ax.plot([rank, rank, x_end], [axis_y, y, y], color="black", lw=0.8)
        ax.text(
            x_end,
            y,
            f"{name} ({rank:.2f})" if left else f"({rank:.2f}) {name}",
            ha="right" if left else "left",
            va="center",
            fontsize=9,
        )
    # Cliques: maximal groups of consecutive algorithms within the CD.
    bottom = axis_y - 0.35 - 0.3 * max(half, k - half)
    if critical_difference is not None and np.isfinite(critical_difference) and k > 1:
        cliques: list[tuple[int, int]] = []
        for i in range(k):
            j = i
            while j + 1 < k and ranks[j + 1] - ranks[i] < critical_difference:
                j += 1
            if j > i and not any(a <= i and j <= b for a, b in cliques):
                cliques.append((i, j))
        for n, (i, j) in enumerate(cliques):
            y = axis_y - 0.15 - 0.1 * n
            ax.hlines(y, ranks[i] - 0.03, ranks[j] + 0.03, color="black", lw=3)
        # The CD itself, as a bar above the axis.
        ax.hlines(axis_y + 0.45, low, low + critical_difference, color="black", lw=1)
        for x in (low, low + critical_difference):
            ax.vlines(x, axis_y + 0.4, axis_y + 0.5, color="black", lw=1)
        ax.text(
            low + critical_difference / 2,
            axis_y + 0.52,
            f"CD = {critical_difference:.2f}",
            ha="center",
            va="bottom",
            fontsize=9,
        )
    ax.set_ylim(bottom - 0.2, axis_y + 0.8)
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path)
