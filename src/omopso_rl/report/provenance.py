"""Where a report comes from: the study, its budgets, seeds and trials, versions, command, time.

``provenance(results_dir, runs, command)`` gathers it from the study's identity file
(``study.json``: its settings, source file, creation time and the versions that ran it), the
runs' ``config.json`` (seeds) and ``budgets.csv``; ``provenance.json`` keeps it beside the report
(``summary.json`` stays the same for the same runs, whenever the report is made) and
``index.html`` shows it at the top. ``budgets.csv`` is copied into the report.
"""

from __future__ import annotations

import csv
import html
import json
import shlex
import shutil
import time
from pathlib import Path

from ..algorithms.names import display_name
from ..run.runner import package_versions
from .loading import RunResult

PROVENANCE_FILE = "provenance.json"
BUDGETS_FILE = "budgets.csv"
# The settings of a study's identity shown on the page, in this order.
SETTINGS = (
    "seed",
    "trials",
    "pop_size",
    "generations",
    "episodes",
    "max_episode_steps",
    "held_out_episodes",
    "hidden",
    "activation",
    "engine",
)


def _study_file(results_dir: Path) -> tuple[Path | None, dict]:
    for path in (results_dir / "study.json", *sorted(results_dir.rglob("study.json"))):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and isinstance(data.get("identity"), dict):
            return path, data
    return None, {}


def _budgets(path: Path) -> dict[str, dict[str, dict[str, int]]]:
    """env -> algorithm -> {"runs", "evaluations", "steps"} (the most of any run) from budgets.csv."""
    out: dict[str, dict[str, dict[str, int]]] = {}
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, csv.Error, UnicodeDecodeError):
        return out
    for row in rows:
        try:
            evaluations, steps = int(row["evaluations"]), int(row["steps"])
        except (KeyError, TypeError, ValueError):
            continue
        cell = out.setdefault(row.get("env", ""), {}).setdefault(
            row.get("algorithm", ""), {"runs": 0, "evaluations": 0, "steps": 0}
        )
        cell["runs"] += 1
        cell["evaluations"] = max(cell["evaluations"], evaluations)
        cell["steps"] = max(cell["steps"], steps)
    return out


def _seeds(runs: list[RunResult]) -> dict[str, dict[str, list]]:
    """env -> algorithm -> the seed of each run, in trial order (from its config.json)."""
    seeds: dict[str, dict[str, list]] = {}
    for run in runs:
        try:
            config = json.loads((Path(run.path) / "config.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            config = {}
        seeds.setdefault(run.env, {}).setdefault(run.algorithm, []).append(config.get("seed"))
    return seeds


def provenance(results_dir: str | Path, runs: list[RunResult], command: list[str] | None) -> dict:
    """Everything that says which study a report shows and how it was made."""
    results_dir = Path(results_dir)
    study_path, study = _study_file(results_dir)
    identity = study.get("identity", {})
    budgets = results_dir / BUDGETS_FILE
    if not budgets.is_file() and study_path is not None:
        budgets = study_path.parent / BUDGETS_FILE
    return {
        "results_dir": str(results_dir),
        "study": {
            "file": None if study_path is None else str(study_path),
            "name": identity.get("name"),
            "source": study.get("source"),
            "source_sha256": study.get("source_sha256"),
            "created": study.get("created"),
            "grown": study.get("grown", []),
            "settings": {k: identity[k] for k in SETTINGS if k in identity},
            "versions": study.get("versions", {}),
        },
        "budgets_file": str(budgets) if budgets.is_file() else None,
        "budgets": _budgets(budgets) if budgets.is_file() else {},
        "seeds": _seeds(runs),
        "report": {
            "command": None if command is None else shlex.join(command),
            "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "versions": package_versions(),
        },
    }


def write_provenance(out_dir: Path, info: dict) -> None:
    """``provenance.json``, and ``budgets.csv`` copied beside it where the study has one."""
    if info.get("budgets_file"):
        shutil.copyfile(info["budgets_file"], out_dir / BUDGETS_FILE)
    elif (out_dir / BUDGETS_FILE).exists():
        (out_dir / BUDGETS_FILE).unlink()  # from an earlier report of another folder
    (out_dir / PROVENANCE_FILE).write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")


def _versions_text(versions: dict) -> str:
    return ", ".join(f"{name} {v}" for name, v in versions.items())


def _seed_text(seeds: list) -> str:
    known = [s for s in seeds if s is not None]
    return ", ".join(str(s) for s in known) if known else "unknown"


def provenance_html(info: dict, trials: dict[str, dict[str, list[str]]]) -> str:
    """The block at the top of index.html: study, settings, budgets, trials, seeds, versions."""
    study = info["study"]
    esc = html.escape
    items = []
    name = study.get("name") or "(no study.json: runs made outside a study)"
    source = f" from <code>{esc(study['source'])}</code>" if study.get("source") else ""
    created = f", started {esc(study['created'])}" if study.get("created") else ""
    items.append(f"<dt>Study</dt><dd><strong>{esc(name)}</strong>{source}{created}</dd>")
    items.append(f"<dt>Runs</dt><dd><code>{esc(info['results_dir'])}</code></dd>")
    settings = study.get("settings", {})
    if settings:
        text = ", ".join(f"{k} = {v}" for k, v in settings.items())
        items.append(f"<dt>Settings</dt><dd>{esc(text)}</dd>")
    rows = []
    for env, per in trials.items():
        for algorithm, labels in per.items():
            budget = info.get("budgets", {}).get(env, {}).get(algorithm, {})
            seeds = info.get("seeds", {}).get(env, {}).get(algorithm, [])
            evaluations = f"{budget['evaluations']:,}" if budget else "–"
            steps = f"{budget['steps']:,}" if budget else "–"
            rows.append(
                f"<tr><td>{esc(env)}</td><td>{esc(display_name(algorithm))}</td>"
                f"<td class='num'>{len(labels)}</td><td>{esc(', '.join(labels))}</td>"
                f"<td>{esc(_seed_text(seeds))}</td><td class='num'>{evaluations}</td>"
                f"<td class='num'>{steps}</td></tr>"
            )
    budgets_link = (
        f" (every run: <a href='{BUDGETS_FILE}'>{BUDGETS_FILE}</a>)"
        if info.get("budgets_file")
        else " (the study folder has no budgets.csv)"
    )
    items.append(
        f"<dt>Trials, seeds and budgets</dt><dd>per environment and algorithm{budgets_link}"
        "<div class='scroll'><table class='provenance'><tr><th>Environment</th>"
        "<th>Algorithm</th><th>Trials</th><th>Trial labels</th><th>Seeds</th>"
        "<th>Evaluations</th><th>Environment steps</th></tr>"
        + "".join(rows)
        + "</table></div></dd>"
    )
    if study.get("versions"):
        items.append(f"<dt>Study ran with</dt><dd>{esc(_versions_text(study['versions']))}</dd>")
    report = info["report"]
    items.append(
        f"<dt>Report</dt><dd>made {esc(report['made'])} with "
        f"{esc(_versions_text(report['versions']))}"
        + (f"; command <code>{esc(report['command'])}</code>" if report.get("command") else "")
        + f" (<a href='{PROVENANCE_FILE}'>{PROVENANCE_FILE}</a>)</dd>"
    )
    return f"<section id='provenance'><dl class='provenance'>{''.join(items)}</dl></section>"
