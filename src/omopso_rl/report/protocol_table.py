"""The protocol of a report: its reference points, the absolute HV of every final set, and
the protocol table (``protocol.csv`` and a table on the page).

Per environment and algorithm the table gives what a reader needs to set the numbers beside
another study's: the objectives, the horizon (episode cap), the γ of the returns shown, the
reference point of the absolute HV (and where it comes from), the episodes per evaluation and
held-out episodes, and the budget in evaluations and in environment steps (the mean over the
trials of each run's last cumulative count: on hopper equal evaluations are not equal steps).
"""

from __future__ import annotations

import csv
import html
from pathlib import Path

import numpy as np

from ..algorithms.names import display_name
from ..analysis.indicators import ABSOLUTE_HV, absolute_hypervolume
from ..analysis.reference_points import declared_point
from ..core.envs import episode_limit
from ..core.errors import UserError
from ..core.testproblems import is_test_problem
from .loading import RunResult
from .protocols import Protocol
from .webpage import note, scroll

PROTOCOL_FILE = "protocol.csv"
FIELDS = (
    "env",
    "algorithm",
    "objectives",
    "horizon",
    "gamma",
    "reference_point",
    "reference_point_source",
    "episodes",
    "held_out_episodes",
    "trials",
    "evaluations",
    "steps",
)


def point_text(point) -> str:
    """A reference point as its values separated by spaces, each as Python's ``repr``."""
    return " ".join(repr(float(v)) for v in point)


def reference_points(
    runs: list[RunResult],
    names: dict[str, list[str]],
    protocol: Protocol,
    overrides: dict[str, np.ndarray],
) -> dict[str, dict]:
    """env -> {"point", "source"}: ``overrides[env]`` where given (``--ref-point``), else the
    protocol's declared point (:func:`~omopso_rl.analysis.reference_points.declared_point`);
    an override of another dimension than the environment's objectives is a one-line
    UserError."""
    points = {}
    for env in dict.fromkeys(r.env for r in runs):
        n = len(names[env])
        if env in overrides:
            point = np.asarray(overrides[env], dtype=float)
            if point.shape != (n,):
                raise UserError(
                    f"--ref-point {env}: {point.size} values, but {env} has {n} objectives "
                    f"({', '.join(names[env])})"
                )
            points[env] = {"point": point.tolist(), "source": "--ref-point"}
        else:
            point, source = declared_point(env, protocol.reference_points, n)
            points[env] = {"point": point.tolist(), "source": source}
    return points


def absolute_rows(
    runs: list[RunResult], finals: dict[tuple, np.ndarray], points: dict[str, dict]
) -> list[tuple]:
    """(env, algorithm, trial, "hv_abs", value): each final set's HV at its reference point."""
    return [
        (
            r.env,
            r.algorithm,
            r.trial,
            ABSOLUTE_HV,
            absolute_hypervolume(finals[(r.env, r.algorithm, r.trial)], points[r.env]["point"]),
        )
        for r in runs
    ]


def _mean_last(values: list[np.ndarray | None]) -> float | None:
    last = [float(v[-1]) for v in values if v is not None and len(v)]
    if not last or not np.isfinite(last).all():
        return None
    return float(np.mean(last))


def protocol_rows(
    runs: list[RunResult],
    names: dict[str, list[str]],
    protocol: Protocol,
    points: dict[str, dict],
    returns: str,
) -> list[dict]:
    """One row of :data:`FIELDS` per environment and algorithm, in the runs' order."""
    groups: dict[tuple[str, str], list[RunResult]] = {}
    for run in runs:
        groups.setdefault((run.env, run.algorithm), []).append(run)
    rows = []
    for (env, algorithm), group in groups.items():
        first = group[0]
        test_problem = is_test_problem(env)
        horizon = None if test_problem else episode_limit(env, first.max_episode_steps)
        rows.append(
            {
                "env": env,
                "algorithm": algorithm,
                "objectives": ";".join(names[env]),
                "horizon": horizon,
                "gamma": None
                if test_problem
                else (protocol.gamma if returns != "training" else 1.0),
                "reference_point": point_text(points[env]["point"]),
                "reference_point_source": points[env]["source"],
                "episodes": None if test_problem else first.episodes,
                "held_out_episodes": first.held_out_episodes,
                "trials": len(group),
                "evaluations": _mean_last([r.evaluations for r in group]),
                "steps": None if test_problem else _mean_last([r.steps for r in group]),
            }
        )
    return rows


def write_protocol_csv(out_dir: Path, rows: list[dict]) -> None:
    """``protocol.csv``: the rows of :func:`protocol_rows` (empty: does not apply)."""
    with open(Path(out_dir) / PROTOCOL_FILE, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)


def _count(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:,.0f}" if float(value).is_integer() else f"{value:,.1f}"


def protocol_html(protocol: dict, rows: list[dict]) -> str:
    """The protocol table of the report's page."""
    head = (
        "Environment",
        "Algorithm",
        "Objectives",
        "Horizon",
        "γ",
        "Reference point",
        "Episodes",
        "Held-out episodes",
        "Trials",
        "Evaluations",
        "Steps",
    )
    body = []
    for row in rows:
        cells = (
            row["env"],
            display_name(row["algorithm"]),
            row["objectives"].replace(";", ", "),
            _count(row["horizon"]),
            "–" if row["gamma"] is None else f"{row['gamma']:g}",
            f"({row['reference_point'].replace(' ', ', ')})",
            _count(row["episodes"]),
            _count(row["held_out_episodes"]),
            str(row["trials"]),
            _count(row["evaluations"]),
            _count(row["steps"]),
        )
        title = html.escape(row["reference_point_source"], quote=True)
        tds = [f"<td>{html.escape(str(c))}</td>" for c in cells]
        tds[5] = f"<td title='{title}'>{html.escape(cells[5])}</td>"
        body.append("<tr>" + "".join(tds) + "</tr>")
    table = (
        "<table><thead><tr>"
        + "".join(f"<th>{h}</th>" for h in head)
        + "</tr></thead><tbody>"
        + "".join(body)
        + "</tbody></table>"
    )
    text = (
        f"Protocol <strong>{html.escape(protocol['name'])}</strong>: "
        f"{html.escape(protocol['description'])}. Per environment and algorithm: the "
        "objectives, the horizon (episode cap, steps), the γ of the returns shown, the "
        "reference point of the absolute HV (hover it for its source), the episodes per "
        "evaluation and held-out episodes, and the budget as the mean over trials of each "
        f"run's evaluations and environment steps. The same rows are in {PROTOCOL_FILE}."
    )
    return "".join(["<h2>Protocol</h2>", note(text), scroll(table)])
