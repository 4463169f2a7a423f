"""The report's figures, listed once (:data:`REPORT_FIGURES`): fronts (Fig. 1), indicator
evolution (Fig. 2), CD diagrams (Fig. 3).

Each :class:`ReportFigure` draws its panels from the report's numbers into ``figures/``
(:func:`draw_figures`, which :mod:`omopso_rl.report.files` calls; the stems go into
``summary.json``'s ``figures`` under the figure's key) and gives the page its heading and
the captions of its panels (:mod:`omopso_rl.report.index_page`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..analysis.indicators import INDICATOR_LABELS
from ..analysis.plots import (
    plot_critical_difference,
    plot_fronts_overlay,
    plot_indicator_evolution,
)
from ..analysis.summary import order_algorithms
from .compute import ReportNumbers
from .loading import safe_name


def _fronts(n: ReportNumbers, folder: Path) -> dict[str, Path]:
    """Each environment's final sets of the best trials over the reference front."""
    stems = {}
    for env in n.summary["environments"]:
        per_algorithm = n.best.get(env, {})
        fronts = {
            a: per_algorithm[a][1] for a in order_algorithms(per_algorithm, n.summary["algorithms"])
        }
        stems[env] = stem = folder / f"fronts_{safe_name(env)}"
        plot_fronts_overlay(
            fronts,
            n.objective_names[env],
            stem,
            title=f"{env}: final fronts ({n.summary.get('returns', 'training')} returns), "
            "best trial by HV",
            reference_front=n.references[env],
        )
    return stems


def _evolution(n: ReportNumbers, folder: Path) -> dict[str, Path]:
    """Each environment's indicators over the generations: median and interquartile band."""
    stems = {}
    for env in n.summary["environments"]:
        panels = {}
        for indicator in n.summary["indicators"]:
            per = n.curves.get(indicator, {}).get(env, {})
            panels[indicator] = {
                a: (per[a]["x"], per[a]["median"], per[a]["q1"], per[a]["q3"])
                for a in order_algorithms(per, n.summary["algorithms"])
            }
        stems[env] = stem = folder / f"evolution_{safe_name(env)}"
        plot_indicator_evolution(panels, stem, xlabel=n.x_axis, title=f"{env} (training returns)")
    return stems


def _critical_differences(n: ReportNumbers, folder: Path) -> dict[str, Path]:
    """Each indicator's (and the pooled) average ranks with the Nemenyi critical difference."""
    stems = {}
    for name in [*n.summary["indicators"], "overall"]:
        analysis = n.summary[name]
        if not analysis["average_ranks"]:
            continue
        label, blocks = indicator_label(name), analysis["n_blocks"]
        title = f"{label} ({blocks} blocks)"
        if analysis.get("descriptive"):
            title = f"{label}, descriptive ({blocks} blocks, not independent: no CD)"
        elif n.summary.get("paired"):
            title = f"{label} ({blocks} environment × trial blocks)"
        stems[name] = stem = folder / f"cd_{name}"
        plot_critical_difference(
            analysis["average_ranks"],
            analysis["critical_difference"],
            stem,
            title=title,
        )
    return stems


def indicator_label(name: str) -> str:
    """An indicator's label, or ``Overall`` for the pooled ranks."""
    return INDICATOR_LABELS.get(name, "Overall")


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report: its key (in ``summary.json``'s ``figures``), its number and
    title on the page, how its panels are drawn (name -> stem, without suffix) and captioned,
    and whether they span the page."""

    key: str
    number: int
    title: str
    draw: Callable[[ReportNumbers, Path], dict[str, Path]]
    caption: Callable[[str], str] = str
    wide: bool = False

    @property
    def heading(self) -> str:
        return f"Figure {self.number}. {self.title}"


REPORT_FIGURES = (
    ReportFigure("fronts", 1, "Pareto fronts", _fronts),
    ReportFigure("evolution", 2, "Evolution of the indicators", _evolution, wide=True),
    ReportFigure(
        "cd",
        3,
        "Ranks, Friedman test and critical differences",
        _critical_differences,
        caption=indicator_label,
    ),
)
FIGURES = {f.key: f for f in REPORT_FIGURES}


def draw_figures(out_dir: Path, numbers: ReportNumbers) -> dict[str, dict[str, str]]:
    """Draw every figure into ``out_dir/figures``: {key: {panel: stem relative to out_dir}}."""
    return {
        f.key: {
            name: str(stem.relative_to(out_dir))
            for name, stem in f.draw(numbers, out_dir / "figures").items()
        }
        for f in REPORT_FIGURES
    }
