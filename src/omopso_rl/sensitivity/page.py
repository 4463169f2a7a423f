"""The analysis's outputs: design, responses and indices as CSV, figures, summary.json, index.html.

- ``design.csv``: every design point, with the value each run got (integers rounded);
- ``responses.csv``: HV and IGD+ of every run (algorithm, problem, point, replicate, seed);
- ``sensitivity.csv``: per algorithm, problem, response and parameter the method's indices
  (Morris: ``mu_star, mu_star_conf, sigma, mu, noise_floor``; Sobol: ``S1, S1_conf, ST,
  ST_conf``);
- ``main_effects.csv``: the mean response at each value of each parameter
  (:func:`~.analysis.main_effects`);
- ``figures/``: per problem, μ*–σ (Morris) and bars with confidence intervals (μ* for Morris,
  S1 and ST for Sobol), each as PNG and SVG;
- ``summary.json``: the settings, the normalisation per problem, every index, the parameters
  ranked per algorithm, problem and response, and the algorithms' total sensitivity;
- ``index.html``: one page showing it all.

Each file is written whole under a temporary name and renamed into place.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
from pathlib import Path

import numpy as np

from ..algorithms.registry import ALGORITHMS, make_algorithm
from ..outputs import write_text_atomic
from ..plots import display_name, save_figure
from ..statistics import json_ready
from .analysis import RESPONSES, analyse, compute_responses, index_columns, main_effects
from .settings import RUN_PARAMETERS, Sensitivity

RESPONSE_LABELS = {"hv": "HV (higher is better)", "igd_plus": "IGD+ (lower is better)"}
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


FILES = (
    "design.csv",
    "responses.csv",
    "sensitivity.csv",
    "main_effects.csv",
    "summary.json",
    "budgets.csv",
)


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(float(v)) if isinstance(v, float) else v for k, v in row.items()})
    write_text_atomic(path, stream.getvalue())


def defaults(sensitivity: Sensitivity) -> dict[str, dict]:
    """Each algorithm's own value of each parameter (the paper's values for ``omopso``): a
    number, a pair where the algorithm draws the value from a range, None where it has a rule
    of its own (e.g. a mutation probability of 1 / n_var)."""
    values: dict[str, dict] = {}
    pop_size = sensitivity.runs[sensitivity.problems[0]]["pop_size"]
    for algorithm in sensitivity.algorithms:
        options = sensitivity.algorithm_options.get(algorithm, {})
        built = make_algorithm(algorithm, pop_size, 2, dict(options))
        own = getattr(built, "parameters", built)
        values[algorithm] = {}
        for parameter in sensitivity.parameters:
            if parameter.option in RUN_PARAMETERS:
                value = pop_size
            else:
                value = options.get(parameter.option, getattr(own, parameter.option, None))
                if parameter.element is not None and isinstance(value, tuple | list):
                    value = value[parameter.element]
            values[algorithm][parameter.name] = _plain(value)
    return values


def _plain(value):
    """A number as float, a pair as a list of floats, anything else as None."""
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return None


def _ranked(rows: list[dict], column: str) -> dict:
    """algorithm -> problem -> response -> parameters, most influential first."""
    ranked: dict = {}
    for row in rows:
        ranked.setdefault(row["algorithm"], {}).setdefault(row["problem"], {}).setdefault(
            row["response"], []
        ).append(row)
    return {
        a: {
            p: {
                r: [x["parameter"] for x in sorted(items, key=lambda x: -_finite(x[column]))]
                for r, items in by_response.items()
            }
            for p, by_response in by_problem.items()
        }
        for a, by_problem in ranked.items()
    }


def _finite(value: float) -> float:
    return value if math.isfinite(value) else -math.inf


def _totals(rows: list[dict], column: str) -> dict:
    """algorithm -> problem -> response -> the sum of ``column`` over the parameters."""
    totals: dict = {}
    for row in rows:
        cell = totals.setdefault(row["algorithm"], {}).setdefault(row["problem"], {})
        value = row[column] if math.isfinite(row[column]) else 0.0
        cell[row["response"]] = cell.get(row["response"], 0.0) + value
    return totals


def _means(rows: list[dict]) -> dict:
    """algorithm -> problem -> response -> mean and standard deviation over every run."""
    values: dict = {}
    for row in rows:
        for response in RESPONSES:
            values.setdefault(row["algorithm"], {}).setdefault(row["problem"], {}).setdefault(
                response, []
            ).append(row[response])
    return {
        a: {
            p: {
                r: {"mean": float(np.nanmean(v)), "std": float(np.nanstd(v, ddof=1))}
                for r, v in by_response.items()
            }
            for p, by_response in by_problem.items()
        }
        for a, by_problem in values.items()
    }


def write_outputs(sensitivity: Sensitivity, out: Path, source: str | None = None) -> dict:
    """Analyse the finished runs under ``out`` and write every output; return the summary."""
    out = Path(out)
    responses = compute_responses(sensitivity, out)
    rows, notes = analyse(sensitivity, responses)
    method = sensitivity.method
    columns = list(index_columns(method))
    names = sensitivity.names
    assert sensitivity.design is not None  # a loaded analysis has its design drawn
    design_rows = [
        {
            "point": point,
            **{p.name: p.value(x) for p, x in zip(sensitivity.parameters, row, strict=True)},
        }
        for point, row in enumerate(sensitivity.design)
    ]
    _write_csv(out / "design.csv", ["point", *names], design_rows)
    _write_csv(
        out / "responses.csv",
        ["algorithm", "problem", "point", "replicate", "seed", *RESPONSES],
        responses.rows,
    )
    _write_csv(
        out / "sensitivity.csv",
        ["algorithm", "problem", "response", "parameter", *columns],
        rows,
    )
    effects = main_effects(sensitivity, responses)
    _write_csv(
        out / "main_effects.csv",
        ["algorithm", "problem", "response", "parameter", "value", "mean", "points"],
        effects,
    )
    main_index = "mu_star" if method == "morris" else "ST"
    figures = draw_figures(sensitivity, rows, out / "figures")
    summary = json_ready(
        {
            "name": sensitivity.name,
            "source": source,
            "method": method,
            "size": sensitivity.size,
            "levels": sensitivity.levels if method == "morris" else None,
            "confidence": 0.95,
            "algorithms": list(sensitivity.algorithms),
            "problems": list(sensitivity.problems),
            "replicates": sensitivity.replicates,
            "design_points": len(sensitivity.design),
            "runs": len(sensitivity.jobs()),
            "parameters": [
                {
                    **p.identity(),
                    "defaults": {a: d[p.name] for a, d in defaults(sensitivity).items()},
                }
                for p in sensitivity.parameters
            ],
            "runs_per_problem": {p: dict(sensitivity.runs[p]) for p in sensitivity.problems},
            "normalisation": responses.normalisation,
            "notes": notes,
            "indices": rows,
            "ranking": {"by": main_index, "order": _ranked(rows, main_index)},
            "total": {"by": main_index, "sum": _totals(rows, main_index)},
            "mean_response": _means(responses.rows),
            "figures": figures,
        }
    )
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_index(out, summary)
    return summary


# --------------------------------------------------------------------------------------------
# Figures


def _colour(algorithm: str):
    from ..plots import algorithm_colour

    known = list(ALGORITHMS)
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
    import matplotlib.pyplot as plt

    from ..report.loading import safe_name

    folder.mkdir(parents=True, exist_ok=True)
    figures: dict[str, dict[str, str]] = {"bars": {}}
    if sensitivity.method == "morris":
        figures["mu_sigma"] = {}
    for problem in sensitivity.problems:
        if not any(r["problem"] == problem for r in rows):
            continue
        stem = safe_name(problem)
        if sensitivity.method == "morris":
            fig, axes = plt.subplots(1, len(RESPONSES), figsize=(11, 4.6), squeeze=False)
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


def _bars(sensitivity: Sensitivity, rows: list[dict], problem: str):
    import matplotlib.pyplot as plt

    names = sensitivity.names
    if sensitivity.method == "morris":
        series = [("mu_star", "mu_star_conf", "μ*", 1.0)]
    else:
        series = [("S1", "S1_conf", "S1", 1.0), ("ST", "ST_conf", "ST", 0.45)]
    groups = [(a, s) for a in sensitivity.algorithms for s in series]
    height = 0.8 / len(groups)
    fig, axes = plt.subplots(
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


# --------------------------------------------------------------------------------------------
# The page

_CSS = """
body { font-family: sans-serif; max-width: 1250px; margin: 2em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figure img { max-width: 1150px; width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #555; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #f3f3f3; } td.name { text-align: left; }
td.top { font-weight: bold; }
.note { color: #555; font-size: 0.9em; }
"""


def _number(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.3g}"


def _figure(stem: str, caption: str) -> str:
    s, c = html.escape(stem), html.escape(caption)
    return (
        f'<figure><a href="{s}.svg"><img src="{s}.png" alt="{c}"></a>'
        f"<figcaption>{c}</figcaption></figure>"
    )


def _parameters_table(summary: dict) -> str:
    algorithms = summary["algorithms"]
    head = "".join(f"<th>{html.escape(display_name(a))}'s value</th>" for a in algorithms)
    parts = [f"<table><tr><th>parameter</th><th>low</th><th>high</th><th>integer</th>{head}</tr>"]
    for p in summary["parameters"]:
        cells = "".join(
            f"<td>{_number(p['defaults'].get(a)) if p['defaults'].get(a) is not None else 'own rule'}</td>"
            for a in algorithms
        )
        parts.append(
            f"<tr><td class='name'>{html.escape(p['name'])}</td><td>{_number(p['low'])}</td>"
            f"<td>{_number(p['high'])}</td><td>{'yes' if p['integer'] else ''}</td>{cells}</tr>"
        )
    parts.append("</table>")
    return "".join(parts)


def _indices_table(summary: dict, problem: str) -> str:
    columns = list(index_columns(summary["method"]))
    main = summary["ranking"]["by"]
    rows = [r for r in summary["indices"] if r["problem"] == problem]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    parts = [f"<table><tr><th>algorithm</th><th>response</th><th>parameter</th>{head}</tr>"]
    for algorithm in summary["algorithms"]:
        for response in RESPONSES:
            order = summary["ranking"]["order"].get(algorithm, {}).get(problem, {}).get(response)
            if not order:
                continue
            selected = {
                r["parameter"]: r
                for r in rows
                if r["algorithm"] == algorithm and r["response"] == response
            }
            for rank, name in enumerate(order):
                r = selected[name]
                cells = "".join(
                    f"<td{' class=top' if c == main and rank == 0 else ''}>{_number(r[c])}</td>"
                    for c in columns
                )
                parts.append(
                    f"<tr><td class='name'>{html.escape(display_name(algorithm))}</td>"
                    f"<td class='name'>{html.escape(response)}</td>"
                    f"<td class='name'>{html.escape(name)}</td>{cells}</tr>"
                )
    parts.append("</table>")
    return "".join(parts)


def _totals_table(summary: dict) -> str:
    main = summary["total"]["by"]
    algorithms = summary["algorithms"]
    head = "".join(
        f"<th>{html.escape(display_name(a))}: sum of {html.escape(main)}</th>"
        f"<th>{html.escape(display_name(a))}: mean ± std over the design</th>"
        for a in algorithms
    )
    parts = [f"<table><tr><th>problem</th><th>response</th>{head}</tr>"]
    for problem in summary["problems"]:
        for response in RESPONSES:
            cells = ""
            for a in algorithms:
                total = summary["total"]["sum"].get(a, {}).get(problem, {}).get(response)
                mean = summary["mean_response"].get(a, {}).get(problem, {}).get(response, {})
                cells += (
                    f"<td>{_number(total)}</td>"
                    f"<td>{_number(mean.get('mean'))} ± {_number(mean.get('std'))}</td>"
                )
            parts.append(
                f"<tr><td class='name'>{html.escape(problem)}</td>"
                f"<td class='name'>{html.escape(response)}</td>{cells}</tr>"
            )
    parts.append("</table>")
    return (
        f"<p class='note'>Sum of {html.escape(main)} over the parameters (lower: less "
        "sensitive), and the response over every run of the design (the level the "
        "sensitivity is measured around).</p>" + "".join(parts)
    )


def write_index(out: Path, summary: dict) -> Path:
    """index.html: settings, parameters, per problem the figures and the indices, the files."""
    method = summary["method"]
    size = (
        f"{summary['size']} trajectories on {summary['levels']} levels"
        if method == "morris"
        else f"{summary['size']} base samples (first and total order)"
    )
    algorithms = ", ".join(display_name(a) for a in summary["algorithms"])
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>omopso-rl sensitivity: {html.escape(summary['name'])}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>Sensitivity analysis: {html.escape(summary['name'])}</h1>",
        f"<p>{html.escape(method.capitalize())} ({html.escape(size)}, SALib) of {html.escape(algorithms)} "
        f"on {len(summary['problems'])} problems: {summary['design_points']} design points × "
        f"{summary['replicates']} replicate(s) × problems × algorithms = {summary['runs']} runs.</p>",
        "<p class='note'>Responses per problem: the final HV, normalised to the best and worst "
        "values of the union of every final set of the analysis (reference point 1.1), and "
        "IGD+ against that union's non-dominated front, in the problem's units; held-out "
        "returns where the runs have them. Each design point's response is the mean over its "
        "replicates.</p>",
    ]
    for note in summary["notes"]:
        parts.append(f"<p class='note'>Not analysed: {html.escape(note)}</p>")
    parts.append("<h2>Parameters</h2>")
    parts.append(_parameters_table(summary))
    parts.append("<h2>Total sensitivity</h2>")
    parts.append(_totals_table(summary))
    for problem in summary["problems"]:
        info = summary["normalisation"].get(problem, {})
        parts.append(f"<h2>{html.escape(problem)}</h2>")
        parts.append(
            f"<p class='note'>{html.escape(info.get('returns', ''))} returns; reference front "
            f"of {info.get('reference_front_size', 0)} points.</p>"
        )
        stem = summary["figures"].get("mu_sigma", {}).get(problem)
        if stem:
            parts.append(_figure(stem, f"{problem}: μ* against σ per parameter"))
        stem = summary["figures"]["bars"].get(problem)
        if stem:
            parts.append(_figure(stem, f"{problem}: indices with 95 % confidence intervals"))
        parts.append(_indices_table(summary, problem))
    parts.append("<h2>Files</h2><ul>")
    parts += [f"<li><a href='{f}'>{f}</a></li>" for f in FILES]
    parts.append("</ul></body></html>")
    path = out / "index.html"
    write_text_atomic(path, "\n".join(parts) + "\n")
    return path
