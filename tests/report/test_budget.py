"""The indicators at fractions of the step budget and each algorithm's cost per run, by hand."""

import csv
from pathlib import Path

import numpy as np
import pytest

from omopso_rl.cli import main
from omopso_rl.report.budget import (
    budget_fractions,
    environment_budgets,
    fractions_markdown,
    generation_at,
    round_points,
    rounds_markdown,
    run_costs,
)
from omopso_rl.report.loading import RunResult


def run(algorithm, trial, steps, wall=None, env="e"):
    generations = np.arange(len(steps))
    return RunResult(
        env=env,
        algorithm=algorithm,
        trial=str(trial),
        path=Path("."),
        objective_names=["a", "b"],
        generations=generations,
        fronts=[np.zeros((1, 2)) for _ in generations],
        evaluations=generations.astype(float),
        steps=np.asarray(steps, dtype=float),
        wall_time=None if wall is None else np.asarray(wall, dtype=float),
    )


# A learns from whole evaluations (100 steps each); B spends 250 steps before its first front.
RUNS = [
    run("A", 0, [100, 200, 300, 400], wall=[1, 2, 3, 4]),
    run("A", 1, [100, 200, 300, 400], wall=[1, 2, 3, 6]),
    run("B", 0, [250, 400], wall=[10, 40]),
]
HV = {("A", "0"): [0.1, 0.2, 0.3, 0.4], ("A", "1"): [0.3, 0.4, 0.5, 0.6], ("B", "0"): [0.5, 0.9]}
ROWS = [
    ("e", algorithm, trial, g, "hv", v)
    for (algorithm, trial), values in HV.items()
    for g, v in enumerate(values)
] + [("e", "A", "0", 0, "igd+", 5.0)]


def by(rows, algorithm, fraction):
    return next(r for r in rows if r["algorithm"] == algorithm and r["fraction"] == fraction)


def test_the_budget_is_the_most_steps_any_run_spent():
    assert environment_budgets(RUNS) == {"e": 400.0}
    assert generation_at(RUNS[0], 250.0) == 1
    assert generation_at(RUNS[0], 99.0) is None
    assert generation_at(RUNS[2], 399.0) == 0


def test_each_fraction_takes_the_last_generation_within_it():
    rows = budget_fractions(ROWS, RUNS)
    assert by(rows, "A", 0.1)["hv_n"] == 0 and by(rows, "A", 0.1)["hv_mean"] is None
    assert by(rows, "A", 0.25)["hv_mean"] == pytest.approx(0.2)  # generation 0 of both trials
    assert by(rows, "A", 0.25)["hv_std"] == pytest.approx(np.std([0.1, 0.3], ddof=1))
    assert by(rows, "A", 0.5)["hv_mean"] == pytest.approx(0.3)  # generation 1
    assert by(rows, "A", 1.0)["hv_mean"] == pytest.approx(0.5)
    assert by(rows, "B", 0.5)["hv_mean"] is None  # its first front came at 250 steps
    assert by(rows, "B", 1.0)["hv_mean"] == pytest.approx(0.9)
    assert by(rows, "B", 1.0)["hv_std"] is None  # one trial
    assert "igd+_mean" not in rows[0]  # only the indicators the table is about
    text = fractions_markdown(rows)
    assert "HV at 25%" in text and "400 steps" in text and "| e | B | – |" in text


def test_every_algorithm_is_read_at_the_steps_of_pgmorls_rounds():
    # PGMORL measures at 150 and 400 steps in both trials; A at every 100.
    runs = [*RUNS[:2], run("pgmorl", 0, [150, 400]), run("pgmorl", 1, [150, 400])]
    rows = [r for r in ROWS if r[1] == "A"] + [
        ("e", "pgmorl", t, g, "hv", v)
        for t, values in (("0", [0.2, 0.7]), ("1", [0.4, 0.5]))
        for g, v in enumerate(values)
    ]
    table = round_points(rows, runs)
    assert [r["steps"] for r in table] == [150.0, 150.0, 400.0, 400.0]  # round by round
    assert {r["algorithm"] for r in table[:2]} == {"A", "pgmorl"}
    at = {(r["steps"], r["algorithm"]): r for r in table}
    assert at[(150.0, "A")]["hv_mean"] == pytest.approx(0.2)  # A's generation 0 (100 steps)
    assert at[(150.0, "pgmorl")]["hv_mean"] == pytest.approx(0.3)
    assert at[(400.0, "A")]["hv_mean"] == pytest.approx(0.5)
    assert at[(400.0, "pgmorl")]["hv_std"] == pytest.approx(np.std([0.7, 0.5], ddof=1))
    assert at[(150.0, "A")]["fraction"] == pytest.approx(150 / 400)
    text = rounds_markdown(table)
    assert "HV at 150 steps (38%)" in text and "| pgmorl | 0.3000 ± 0.1414 | 0.6000" in text
    assert round_points(ROWS, RUNS) == []  # no PGMORL, no table


def test_costs_are_mean_wall_time_and_pooled_steps_per_second():
    rows = {r["algorithm"]: r for r in run_costs(RUNS)}
    assert rows["A"]["wall_time_s"] == pytest.approx(5.0)
    assert rows["A"]["steps_per_s"] == pytest.approx(800 / 10)
    assert rows["B"]["steps_per_s"] == pytest.approx(10.0)
    assert run_costs([run("C", 0, [1, 2])])[0]["steps_per_s"] is None  # no wall time recorded


def synthetic_report(tmp_path, algorithms) -> Path:
    """The report of two synthetic trials of each algorithm on mo-swimmer-v5."""
    from test_report import write_synthetic_run

    study = tmp_path / "study"
    for algorithm in algorithms:
        for trial in range(2):
            write_synthetic_run(study, "mo-swimmer-v5", algorithm, trial)
    out = tmp_path / "report"
    assert main(["report", str(study), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_the_report_writes_both_tables(tmp_path):
    out = synthetic_report(tmp_path, ("omopso", "nsga2"))
    with open(out / "budget_fractions.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["fraction"] for r in rows} == {"0.1", "0.25", "0.5", "1.0"}
    assert len(rows) == 2 * 4
    full = [r for r in rows if r["fraction"] == "1.0"]
    finals = {}
    with open(out / "indicators.csv", newline="") as handle:
        for r in csv.DictReader(handle):
            if r["indicator"] == "hv" and r["generation"] == "2":
                finals.setdefault(r["algorithm"], []).append(float(r["value"]))
    for r in full:
        assert float(r["hv_mean"]) == pytest.approx(np.mean(finals[r["algorithm"]]))
    assert (out / "run_costs.md").read_text().count("mo-swimmer-v5") == 2
    page = (out / "index.html").read_text()
    assert "budget_fractions.md" in page and "run_costs.md" in page
    assert not (out / "pgmorl_rounds.csv").exists() and "pgmorl_rounds" not in page


@pytest.mark.slow
def test_a_study_with_pgmorl_gets_the_table_at_its_rounds(tmp_path, monkeypatch):
    import test_report

    monkeypatch.setitem(test_report.RADIUS, "pgmorl", 1.0)
    monkeypatch.setitem(test_report.HELD_OUT_RADIUS, "pgmorl", 1.0)
    out = synthetic_report(tmp_path, ("omopso", "pgmorl"))
    with open(out / "pgmorl_rounds.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    # the synthetic runs measure at 1,006, 2,006 and 3,006 steps (tests/report/test_report.py)
    assert [(r["steps"], r["algorithm"]) for r in rows[:2]] == [
        ("1006.0", "omopso"),
        ("1006.0", "pgmorl"),
    ]
    assert sorted({float(r["steps"]) for r in rows}) == [1006.0, 2006.0, 3006.0]
    fractions = {
        r["algorithm"]: r
        for r in csv.DictReader((out / "budget_fractions.csv").read_text().splitlines())
        if r["fraction"] == "1.0"
    }
    last = [r for r in rows if r["steps"] == "3006.0"]
    for r in last:
        assert float(r["hv_mean"]) == pytest.approx(float(fractions[r["algorithm"]]["hv_mean"]))
    assert "HV at 2,006 steps (67%)" in (out / "pgmorl_rounds.md").read_text()
    assert "pgmorl_rounds.md" in (out / "index.html").read_text()
