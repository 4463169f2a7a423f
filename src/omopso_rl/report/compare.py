"""Studies of one budget that differ in their policy set-up, on one normalisation.

A report compares the algorithms of one study, whose runs share every setting (it refuses a
folder that mixes studies). To ask what a set-up buys (a linear policy, normalised
observations, the alive-bonus shift: docs/algorithm.md, "Policy set-ups"), the same algorithms'
runs of several studies are set side by side here:

- every study must have the same budget (swarm size, generations, episodes per evaluation,
  episode cap and held-out episodes): otherwise a set-up's numbers would carry another budget;
- the studies may also differ in an algorithm's options (``[algorithm_options]``: an ablation
  of one algorithm against the study it came from); a set-up whose runs have options names
  them beside its policy set-up;
- the HV of every run's held-out final set is normalised with the bounds of *all* the studies'
  final sets of that environment (the report's rule, reference point 1.1), so one number means
  the same in every column; beside it the absolute HV at the protocol's declared reference
  point, EUM, the number of policies and the mean held-out episode length (steps);
- each set-up is tested against the first (the baseline) per environment and indicator by a
  two-sided Wilcoxon signed-rank test over (algorithm, trial) blocks present in both, Holm-
  corrected over the other set-ups: in a paired study with one study seed, trial k of every
  set-up meets the same training and held-out episodes.

:func:`compare_setups` computes; :func:`write_comparison` writes ``comparison.csv`` (one row
per run), ``comparison.json`` and ``comparison.md``.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..algorithms.names import display_name
from ..analysis.indicators import (
    absolute_hypervolume,
    bounded_hypervolume,
    expected_utility,
)
from ..analysis.rank_tests import signed_rank
from ..analysis.reference_points import declared_point
from ..analysis.winner_tests import holm
from ..core.errors import UserError
from .indicator_values import environment_bounds, final_episodes, final_set
from .loading import RunResult, discounted_runs, load_results, trial_key
from .protocols import Protocol, protocol_of

# What must be equal in every compared study (config.json keys), and what describes a set-up.
BUDGET_KEYS = ("pop_size", "generations", "episodes", "max_episode_steps")
SETUP_KEYS = (
    "hidden",
    "activation",
    "bounds",
    "observation_filter",
    "obs_std_floor",
    "alive_shift",
)
INDICATORS = ("hv", "hv_abs", "eum", "cardinality", "episode_length")
LABELS = {
    "hv": "HV (one normalisation)",
    "hv_abs": "HV at r",
    "eum": "EUM",
    "cardinality": "policies",
    "episode_length": "held-out episode (steps)",
}
TESTED = ("hv", "hv_abs", "eum")  # the indicators tested against the baseline (higher is better)
ALPHA = 0.05


@dataclass
class Setup:
    """One study of the comparison."""

    label: str
    path: Path
    runs: list[RunResult]
    settings: dict  # SETUP_KEYS -> value (the study's own)
    episode_lengths: dict[Path, float]  # run folder -> its mean held-out episode (steps)


def _config(run: RunResult) -> dict:
    return json.loads((run.path / "config.json").read_text(encoding="utf-8"))


def _episode_length(run: RunResult, config: dict) -> float:
    """The mean length (steps) of the held-out episodes of the run's final set."""
    info = config.get("held_out") or {}
    policies = len(run.held_out) if run.held_out is not None else 0
    episodes = int(info.get("episodes") or 0)
    if not policies or not episodes or "steps" not in info:
        return float("nan")
    return float(info["steps"]) / (episodes * policies)


def _algorithm_options(runs: list[RunResult], configs: list[dict]) -> dict[str, dict]:
    """Each algorithm's options (``[algorithm_options]``) where its runs have any."""
    options: dict[str, dict] = {}
    for run, config in zip(runs, configs, strict=True):
        if config.get("algorithm_options"):
            options.setdefault(run.algorithm, config["algorithm_options"])
    return options


def _labels(paths: list[Path], names: list[str]) -> list[str]:
    """The studies' names without the prefix they share (``setup-full-paper`` -> ``paper``)."""
    prefix = os.path.commonprefix(names) if len(names) > 1 else ""
    prefix = prefix[: prefix.rfind("-") + 1] if "-" in prefix else ""
    labels = [n[len(prefix) :] or n for n in names]
    return labels if len(set(labels)) == len(labels) else [str(p) for p in paths]


def load_setups(folders: list[Path], labels: list[str] | None = None, trials=None) -> list[Setup]:
    """Each study folder's runs, checked to share one budget; a one-line UserError otherwise."""
    if len(folders) < 2:
        raise UserError("compare needs at least two study folders")
    if labels is not None and len(labels) != len(folders):
        raise UserError(f"--labels gives {len(labels)} names for {len(folders)} study folders")
    loaded, names, budgets = [], [], []
    for folder in folders:
        runs, _ = load_results(folder, trials=trials)
        configs = [_config(r) for r in runs]
        budget = {k: configs[0].get(k) for k in BUDGET_KEYS}
        budget["held_out_episodes"] = runs[0].held_out_episodes
        settings = {k: configs[0].get(k) for k in SETUP_KEYS}
        options = _algorithm_options(runs, configs)
        if options:  # only when given, so a comparison of set-ups alone reads as before
            settings["algorithm_options"] = options
        lengths = {r.path: _episode_length(r, c) for r, c in zip(runs, configs, strict=True)}
        loaded.append((folder, runs, settings, lengths))
        names.append(str((configs[0].get("study") or {}).get("name") or Path(folder).name))
        budgets.append(budget)
        missing = [str(r.path) for r in runs if r.held_out is None]
        if missing:
            raise UserError(f"{missing[0]} has no held-out returns (omopso-rl held-out {folder})")
    for folder, budget in zip(folders[1:], budgets[1:], strict=True):
        for key, value in budget.items():
            if value != budgets[0][key]:
                raise UserError(
                    f"{folder} has another budget than {folders[0]} ({key}: {value!r} against "
                    f"{budgets[0][key]!r}); compare studies of one budget"
                )
    labels = labels if labels is not None else _labels(list(folders), names)
    if len(set(labels)) != len(labels):
        raise UserError(f"--labels must be distinct, got {', '.join(labels)}")
    return [
        Setup(label, Path(folder), runs, settings, lengths)
        for label, (folder, runs, settings, lengths) in zip(labels, loaded, strict=True)
    ]


def compare_setups(setups: list[Setup], protocol: Protocol | str = "paper") -> dict:
    """Every run's numbers on one normalisation per environment, the set-ups' means, and the
    tests of each set-up against the first (module docstring)."""
    protocol = protocol_of(protocol) if isinstance(protocol, str) else protocol
    shown = {  # the protocol's returns standing for the held-out returns
        s.label: discounted_runs(s.runs, s.path, protocol.gamma) if protocol.discounted else s.runs
        for s in setups
    }
    envs = list(dict.fromkeys(r.env for s in setups for r in shown[s.label]))
    rows: list[dict] = []
    points = {}
    for env in envs:
        runs = [(s, r) for s in setups for r in shown[s.label] if r.env == env]
        finals = [final_set(r, "held-out") for _, r in runs]
        bounds, _ = environment_bounds(finals, [final_episodes(r, "held-out") for _, r in runs])
        point, source = declared_point(env, protocol.reference_points, len(finals[0][0]))
        points[env] = {"point": point.tolist(), "source": source}
        for (setup, run), final in zip(runs, finals, strict=True):
            rows.append(
                {
                    "env": env,
                    "setup": setup.label,
                    "algorithm": run.algorithm,
                    "trial": run.trial,
                    "hv": bounded_hypervolume(final, bounds),
                    "hv_abs": absolute_hypervolume(final, point),
                    "eum": expected_utility(final),
                    "cardinality": float(len(final)),
                    "episode_length": setup.episode_lengths[run.path],
                }
            )
    return {
        "protocol": protocol.name,
        "setups": [{"label": s.label, "path": str(s.path), "settings": s.settings} for s in setups],
        "reference_points": points,
        "rows": rows,
        "means": _means(rows),
        "tests": _tests(rows, [s.label for s in setups]),
    }


def _means(rows: list[dict]) -> list[dict]:
    """Per environment, algorithm and set-up: each indicator's mean over trials, and the
    worst HV (the lowest trial)."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["algorithm"], row["setup"]), []).append(row)
    means = []
    for (env, algorithm, setup), members in groups.items():
        entry = {"env": env, "algorithm": algorithm, "setup": setup, "trials": len(members)}
        for name in INDICATORS:
            entry[name] = float(np.mean([m[name] for m in members]))
        entry["hv_worst"] = float(np.min([m["hv"] for m in members]))
        means.append(entry)
    return means


def _tests(rows: list[dict], labels: list[str]) -> list[dict]:
    """Each set-up against the baseline (``labels[0]``): per environment and indicator, the
    signed-rank test over the (algorithm, trial) blocks both hold, Holm over the set-ups."""
    baseline, tests = labels[0], []
    value = {(r["env"], r["setup"], r["algorithm"], r["trial"]): r for r in rows}
    for env in dict.fromkeys(r["env"] for r in rows):
        for name in TESTED:
            found = []
            for label in labels[1:]:
                blocks = sorted(
                    (a, t)
                    for (e, s, a, t) in value
                    if e == env and s == label and (env, baseline, a, t) in value
                )
                if not blocks:
                    continue
                x = np.array([value[(env, label, a, t)][name] for a, t in blocks])
                y = np.array([value[(env, baseline, a, t)][name] for a, t in blocks])
                test = signed_rank(x, y, True, ALPHA)
                found.append(
                    {
                        "env": env,
                        "indicator": name,
                        "setup": label,
                        "baseline": baseline,
                        "blocks": len(blocks),
                        "better_in": int(np.sum(x > y)),
                        "median_difference": float(np.median(x - y)),
                        "p_value": None if test is None else test["p_value"],
                    }
                )
            p_values = [f["p_value"] for f in found if f["p_value"] is not None]
            adjusted = iter(holm(p_values)) if p_values else iter(())
            for entry in found:
                entry["p_holm"] = next(adjusted) if entry["p_value"] is not None else None
                better = entry["p_holm"] is not None and entry["p_holm"] < ALPHA
                entry["outcome"] = (
                    ("better" if entry["median_difference"] > 0 else "worse") if better else "tie"
                )
                tests.append(entry)
    return tests


def _describe(settings: dict) -> str:
    hidden = settings.get("hidden")
    network = "linear" if hidden == [] else "-".join(str(h) for h in hidden or [4, 4, 4])
    parts = [network]
    if settings.get("observation_filter") not in (None, "none"):
        parts.append(f"{settings['observation_filter']} observations")
    if settings.get("alive_shift"):
        parts.append(f"shift {settings['alive_shift']:g}")
    for algorithm, options in (settings.get("algorithm_options") or {}).items():
        given = ", ".join(f"{key} = {value!r}" for key, value in options.items())
        parts.append(f"{display_name(algorithm)} with {given}")
    return ", ".join(parts)


def _number(value: float, name: str) -> str:
    if not np.isfinite(value):
        return "–"
    if name in ("hv",):
        return f"{value:.3f}"
    if name in ("cardinality", "episode_length"):
        return f"{value:.1f}" if name == "cardinality" else f"{value:.0f}"
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.4e}"


def markdown(comparison: dict) -> str:
    """The comparison as Markdown: per environment one table per indicator, then the tests."""
    labels = [s["label"] for s in comparison["setups"]]
    lines = [
        "# Policy set-ups on one normalisation",
        "",
        f"Protocol: {comparison['protocol']}. Set-ups (the first is the baseline of the tests):",
        "",
    ]
    for setup in comparison["setups"]:
        lines.append(f"- **{setup['label']}**: {_describe(setup['settings'])} (`{setup['path']}`)")
    means = {(m["env"], m["algorithm"], m["setup"]): m for m in comparison["means"]}
    for env, point in comparison["reference_points"].items():
        present = [lab for lab in labels if any(k[0] == env and k[2] == lab for k in means)]
        algorithms = list(dict.fromkeys(k[1] for k in means if k[0] == env))
        lines += ["", f"## {env}", "", f"HV at r: r = {point['point']} ({point['source']})."]
        for name in INDICATORS:
            suffix = " (mean, worst trial)" if name == "hv" else " (mean over trials)"
            lines += ["", f"{LABELS[name]}{suffix}:", ""]
            lines.append("| algorithm | " + " | ".join(present) + " |")
            lines.append("| --- |" + " --- |" * len(present))
            for algorithm in algorithms:
                cells = []
                for label in present:
                    m = means.get((env, algorithm, label))
                    if m is None:
                        cells.append("")
                    elif name == "hv":
                        cells.append(f"{m['hv']:.3f} ({m['hv_worst']:.3f})")
                    else:
                        cells.append(_number(m[name], name))
                lines.append(f"| {display_name(algorithm)} | " + " | ".join(cells) + " |")
        tests = [t for t in comparison["tests"] if t["env"] == env]
        if tests:
            lines += [
                "",
                "Against the baseline (two-sided signed-rank over (algorithm, trial) blocks, "
                "Holm over the set-ups):",
                "",
                "| indicator | set-up | blocks | better in | median difference | p | p (Holm) "
                "| outcome |",
                "| --- | --- | --- | --- | --- | --- | --- | --- |",
            ]
            for t in tests:
                p = "–" if t["p_value"] is None else f"{t['p_value']:.3g}"
                q = "–" if t["p_holm"] is None else f"{t['p_holm']:.3g}"
                lines.append(
                    f"| {LABELS[t['indicator']]} | {t['setup']} | {t['blocks']} | "
                    f"{t['better_in']} | {_number(t['median_difference'], t['indicator'])} | "
                    f"{p} | {q} | {t['outcome']} |"
                )
    return "\n".join(lines) + "\n"


def rows_csv(comparison: dict) -> str:
    """One row per run: env, setup, algorithm, trial and every indicator."""
    buffer = io.StringIO()
    columns = ["env", "setup", "algorithm", "trial", *INDICATORS]
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in sorted(
        comparison["rows"],
        key=lambda r: (r["env"], r["setup"], r["algorithm"], trial_key(str(r["trial"]))),
    ):
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def write_comparison(comparison: dict, folder: Path) -> None:
    """``comparison.csv``, ``comparison.json`` and ``comparison.md`` in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "comparison.csv").write_text(rows_csv(comparison), encoding="utf-8")
    (folder / "comparison.json").write_text(
        json.dumps({k: v for k, v in comparison.items() if k != "rows"}, indent=2) + "\n",
        encoding="utf-8",
    )
    (folder / "comparison.md").write_text(markdown(comparison), encoding="utf-8")
