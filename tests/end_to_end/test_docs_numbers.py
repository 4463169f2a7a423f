"""Sentences of README.md and docs/results.md that quote numbers, checked against the CSVs and
run folders in docs/ that they come from."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from statistics import mean

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _text(name: str) -> str:
    return " ".join((ROOT / name).read_text(encoding="utf-8").split())  # lines joined


def _wall_times(env: str) -> dict[str, float]:
    """algorithm -> the mean final wall time of its runs in the PGMORL-schedule study."""
    walls: dict[str, list[float]] = {}
    for history in (DOCS / f"pgmorl-paper-{env}-study" / "runs").glob("*/*/*/history.csv"):
        with open(history, newline="") as handle:
            last = list(csv.DictReader(handle))[-1]
        walls.setdefault(history.parts[-3], []).append(float(last["wall_time_s"]))
    return {algorithm: mean(values) for algorithm, values in walls.items()}


def _cost_range(env: str) -> str:
    walls = _wall_times(env)
    if "pgmorl" not in walls:
        pytest.skip(f"no run folders of the PGMORL-schedule study on {env} here")
    ratios = [walls["pgmorl"] / w for a, w in walls.items() if a != "pgmorl"]
    return f"{min(ratios):.1f}–{max(ratios):.1f}"


def test_pgmorls_cost_is_quoted_per_environment():
    swimmer, halfcheetah = _cost_range("swimmer"), _cost_range("halfcheetah")
    # the README quotes no results: they are in docs/results.md
    readme, results = _text("README.md"), _text("docs/results.md")
    assert f"{swimmer} times the wall time of one of the others on swimmer" in results
    assert f"{halfcheetah} times on halfcheetah" in results
    assert "12–13 times the wall time" not in readme + results
    assert f"could have run {halfcheetah} times its budget" in _text("docs/results.md")


def _overall_ranks(table: Path) -> tuple[dict[str, float], float]:
    ranks, cd = {}, None
    for line in table.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == "Nemenyi CD":
            cd = float(cells[-1])
        elif len(cells) == 5 and re.fullmatch(r"[\d.]+", cells[-1]):
            ranks[cells[0]] = float(cells[-1])
    assert cd is not None
    return ranks, cd


def test_the_panels_top_group_is_counted_from_its_ranks():
    ranks, cd = _overall_ranks(DOCS / "panel" / "ranks.md")
    best = min(ranks.values())
    inside = sorted((r, a) for a, r in ranks.items() if r - best <= cd)
    words = {7: "seven", 8: "eight", 9: "nine"}
    assert inside[-1][1] == "NSGA-II" and len(inside) == 8
    readme, results = _text("README.md"), _text("docs/results.md")
    assert f"the first {words[len(inside)]} are not separated" in results
    assert "first seven" not in readme and "first seven are not separated" not in results


def test_the_hopper_reading_says_whose_steps_it_counts():
    """The budget fractions are of the most steps any run spent, not of OMOPSO-RL's own."""
    results = _text("docs/results.md")
    assert "stops rising after 10 % of the steps" not in results
    with open(DOCS / "panel-full" / "budgets.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["env"] == "mo-hopper-v5"]
    most = max(int(r["steps"]) for r in rows)
    omopso = sorted(int(r["steps"]) for r in rows if r["algorithm"] == "omopso")
    assert (
        f"by {most // 10:,} steps (10 % of the most steps any hopper run spent, {most:,}" in results
    )
    assert (
        f"spend {omopso[0]:,}–{omopso[-1]:,} steps on them (mean {round(mean(omopso)):,})"
        in results
    )
    ended = sum(s <= most // 10 for s in omopso)
    assert ended == 1 and "one of its five runs had ended" in results
