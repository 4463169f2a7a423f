"""The analysis's outputs: design, responses and indices as CSV, figures, summary.json, index.html.

- ``design.csv``: every design point, with the value each run got (integers rounded);
- ``responses.csv``: HV and IGD+ of every run (algorithm, problem, point, replicate, seed);
- ``sensitivity.csv``: per algorithm, problem, response and parameter the method's indices
  (Morris: ``mu_star, mu_star_conf, sigma, mu, noise_floor``; Sobol: ``S1, S1_conf, ST,
  ST_conf``);
- ``main_effects.csv``: the mean response at each value of each parameter
  (:func:`~.analysis.main_effects`);
- ``figures/``: per problem, μ*–σ (Morris) and bars with confidence intervals (μ* for Morris,
  S1 and ST for Sobol), each as PNG and SVG (:mod:`~omopso_rl.sensitivity.figures`);
- ``summary.json``: the settings, the normalisation per problem, every index, the parameters
  ranked per algorithm, problem and response, and the algorithms' total sensitivity;
- ``index.html``: one page showing it all, built with the report's page toolkit
  (:mod:`omopso_rl.report.webpage`).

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

from ..algorithms.names import display_name
from ..algorithms.registry import make_algorithm
from ..analysis.summary import json_ready
from ..report.webpage import SENSITIVITY_CSS, figure, files_list, head, note, write_page
from ..run.outputs import write_text_atomic
from .analysis import RESPONSES, analyse, compute_responses, index_columns, main_effects
from .figures import draw_figures
from .file import RUN_PARAMETERS, Sensitivity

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


def _number(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.3g}"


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
    return note(
        f"Sum of {html.escape(main)} over the parameters (lower: less sensitive), and the "
        "response over every run of the design (the level the sensitivity is measured around)."
    ) + "".join(parts)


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
        *head(f"omopso-rl sensitivity: {summary['name']}", SENSITIVITY_CSS),
        f"<h1>Sensitivity analysis: {html.escape(summary['name'])}</h1>",
        f"<p>{html.escape(method.capitalize())} ({html.escape(size)}, SALib) of {html.escape(algorithms)} "
        f"on {len(summary['problems'])} problems: {summary['design_points']} design points × "
        f"{summary['replicates']} replicate(s) × problems × algorithms = {summary['runs']} runs.</p>",
        note(
            "Responses per problem: the final HV, normalised to the best and worst values of "
            "the union of every final set of the analysis (reference point 1.1), and IGD+ "
            "against that union's non-dominated front, in the problem's units; held-out "
            "returns where the runs have them. Each design point's response is the mean over "
            "its replicates."
        ),
    ]
    parts += [note(f"Not analysed: {html.escape(n)}") for n in summary["notes"]]
    parts.append("<h2>Parameters</h2>")
    parts.append(_parameters_table(summary))
    parts.append("<h2>Total sensitivity</h2>")
    parts.append(_totals_table(summary))
    for problem in summary["problems"]:
        info = summary["normalisation"].get(problem, {})
        parts.append(f"<h2>{html.escape(problem)}</h2>")
        parts.append(
            note(
                f"{html.escape(info.get('returns', ''))} returns; reference front of "
                f"{info.get('reference_front_size', 0)} points."
            )
        )
        stem = summary["figures"].get("mu_sigma", {}).get(problem)
        if stem:
            parts.append(figure(stem, f"{problem}: μ* against σ per parameter"))
        stem = summary["figures"]["bars"].get(problem)
        if stem:
            parts.append(figure(stem, f"{problem}: indices with 95 % confidence intervals"))
        parts.append(_indices_table(summary, problem))
    return write_page(out, [*parts, *files_list(FILES)])
