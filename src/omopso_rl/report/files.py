"""Writing the report's folder from its numbers: CSV files, tables, figures, videos, the page.

:func:`write_files` takes the :class:`~omopso_rl.report.compute.ReportNumbers` and the
provenance of a report and writes every file of the report (docs/report.md lists them) into a
new, empty folder; it computes nothing but the figures, the videos and the page that show the
numbers, and returns ``summary.json``'s content.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..algorithms.names import display_name
from ..analysis.summary import json_ready
from ..run.render import Rendering
from . import utility_table as utility
from .budget import write_budget_tables
from .compute import ReportNumbers
from .figures import draw_figures
from .index_page import write_index
from .interactive import front_html, write_plotly_js
from .loading import Warn, safe_name
from .protocol_table import write_protocol_csv
from .provenance import write_provenance
from .tables import (
    EFFICIENCY_FIELDS,
    efficiency_markdown,
    ranks_markdown,
    table_latex,
    table_markdown,
    write_table_csv,
)
from .videos import render_videos
from .worst_runs import write_worst_runs


def _write_fronts(folder: Path, fronts: dict[str, np.ndarray], names: dict[str, list[str]]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for env, front in fronts.items():
        with open(folder / f"{safe_name(env)}.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(names[env])
            writer.writerows([repr(float(v)) for v in row] for row in front)


def _in_folder_order(rows: Iterable[tuple]) -> list[tuple]:
    """Rows ``(env, algorithm, trial, ...)`` by environment, algorithm and trial, as the run
    folders sort (the tables and figures follow the study's order, the data files the
    folders'); rows of one run keep their order."""
    return sorted(rows, key=lambda row: (row[0], row[1], row[2]))


def _write_long(path: Path, header: list[str], rows: Iterable[tuple], tail: tuple = ()) -> None:
    """A long-form indicator file: each row's last column (the value) as ``repr(float)``,
    then ``tail``."""
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([*row[:-1], repr(float(row[-1])), *tail] for row in rows)


def _write_efficiency(out_dir: Path, rows: list[dict]) -> None:
    with open(out_dir / "sample_efficiency.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=EFFICIENCY_FIELDS)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    (out_dir / "sample_efficiency.md").write_text(efficiency_markdown(rows), encoding="utf-8")


def _write_tables(out_dir: Path, numbers: ReportNumbers) -> None:
    """The reference fronts, the indicators, Table 1 and Table 2, sample efficiency, budgets."""
    n = numbers
    _write_fronts(out_dir / "reference_fronts", n.references, n.objective_names)
    if n.returns != "training":
        _write_fronts(
            out_dir / "reference_fronts" / "training", n.training_references, n.objective_names
        )
    _write_long(
        out_dir / "indicators.csv",
        ["env", "algorithm", "trial", "generation", "indicator", "value"],
        [*_in_folder_order(n.indicator_rows), *_in_folder_order(n.generation_utility)],
    )
    returns = n.returns
    if n.protocol.discounted and returns != "training":
        returns = f"{returns} gamma={n.protocol.gamma:g}"
    _write_long(
        out_dir / "final_indicators.csv",
        ["env", "algorithm", "trial", "indicator", "value", "returns"],
        [
            *_in_folder_order(n.final_rows),
            *_in_folder_order(n.utility_rows),
            *_in_folder_order(n.absolute_rows),
        ],
        (returns,),
    )
    write_protocol_csv(out_dir, n.protocol_rows)
    _write_efficiency(out_dir, n.efficiency)
    write_budget_tables(out_dir, n.fractions, n.costs, display_name, n.rounds)
    (out_dir / "table.md").write_text(table_markdown(n.summary), encoding="utf-8")
    (out_dir / "ranks.md").write_text(ranks_markdown(n.summary), encoding="utf-8")
    (out_dir / "table.tex").write_text(table_latex(n.summary), encoding="utf-8")
    write_table_csv(n.summary, out_dir / "table.csv")
    utility.write_utility(out_dir, n.utility, n.objective_names)
    write_worst_runs(out_dir, n.worst)


def write_files(
    out_dir: Path,
    numbers: ReportNumbers,
    provenance: dict,
    video_rendering: Rendering | None,
    progress: bool,
    warn: Warn,
) -> dict:
    """Write the whole report of ``numbers`` into the (new, empty) folder ``out_dir``, with
    videos where ``video_rendering`` is given; return ``summary.json``'s content."""
    n = numbers
    _write_tables(out_dir, n)
    summary = {**n.summary, "utility": n.utility}
    figures = draw_figures(out_dir, n)
    rendered = {}
    if video_rendering:
        rendered = render_videos(
            out_dir, n.runs, n.best, n.policies, n.objective_names, video_rendering, progress, warn
        )
    write_plotly_js(out_dir)
    interactive = {
        env: front_html(
            safe_name(env),
            f"{env}: best trials, {n.returns} returns",
            n.best.get(env, {}),
            n.policies.get(env, {}),
            n.references[env],
            n.objective_names[env],
            rendered.get(env),
            "held-out mean" if n.returns == "held-out" else "training mean",
            summary["algorithms"],
        )
        for env in summary["environments"]
    }
    summary = json_ready(
        {
            **summary,
            **n.details,
            "figures": figures,
            "videos": rendered,
            "protocol_table": n.protocol_rows,
        }
    )
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    write_provenance(out_dir, provenance)
    write_index(out_dir, summary, figures, n.x_axis, interactive, provenance)
    return summary
