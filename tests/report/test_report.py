"""``omopso-rl report`` on synthetic study folders: every file written, numbers checked.

The synthetic study has known answers: on every environment nsga2's final fronts are the same
points on a sphere of radius 2 (so they are the reference front), omopso's lie inside at radius
1.5 and moead's at radius 1, each with a little noise per trial. On held-out episodes the order
changes: nsga2's final sets fall to radius 1.2, omopso's to 1.4 and moead's to 0.9, so a report
on held-out returns ranks omopso first.
"""

import csv
import json
import re
import shutil

import numpy as np
import pytest
from pymoo.indicators.gd_plus import GDPlus
from pymoo.indicators.hv import HV
from pymoo.indicators.igd_plus import IGDPlus

from omopso_rl.algorithms.names import display_name
from omopso_rl.analysis import plots
from omopso_rl.analysis.indicators import normalise
from omopso_rl.analysis.plots import plot_critical_difference, plot_front
from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.report import build_report, efficiency_markdown, evolution_curves
from omopso_rl.report.indicator_values import sample_efficiency
from omopso_rl.report.tables import cell_text, table_decimals
from omopso_rl.run.folder import HISTORY_COLUMNS, RunRecord, write_run

pytestmark = pytest.mark.slow  # builds synthetic studies and reports them (module fixtures)

ENVIRONMENTS = {"mo-swimmer-v5": 2, "mo-hopper-v5": 3}
RADIUS = {"omopso": 1.5, "nsga2": 2.0, "moead": 1.0}
HELD_OUT_RADIUS = {"omopso": 1.4, "nsga2": 1.2, "moead": 0.9}
HELD_OUT_EPISODES = 7
TRAINING = ["--returns", "training", "--hv", "reference-front"]  # the earlier report
TRIALS = 4
GENERATIONS = 2
POINTS = 6
SPEC = PolicySpec(obs_dim=2, action_type="discrete", action_dim=2, hidden=(2,))


def directions(m: int, seed: int) -> np.ndarray:
    d = np.abs(np.random.default_rng(seed).normal(size=(POINTS, m)))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def held_out_front(env, algorithm, trial):
    """The synthetic held-out returns of a final set (a little noise per trial)."""
    m = ENVIRONMENTS.get(env, 2)
    noise = 0.03 * np.random.default_rng([trial, len(algorithm), m, 7]).random()
    return directions(m, seed=m) * (HELD_OUT_RADIUS[algorithm] - noise)


def write_synthetic_run(
    root, env, algorithm, trial, generations=GENERATIONS, trial_value=None, held_out=True
):
    m = ENVIRONMENTS.get(env, 2)
    rng = np.random.default_rng([trial, len(algorithm), m])
    base = directions(m, seed=m)
    fronts = {}
    for g in range(generations + 1):
        radius = RADIUS[algorithm] * (0.5 + 0.5 * g / max(generations, 1))
        noise = 0.0 if algorithm == "nsga2" else 0.02 * rng.random()
        fronts[g] = base * (radius - noise)
    history = {c: np.arange(generations + 1) for c in HISTORY_COLUMNS}
    history["evaluations"] = 10 * (np.arange(generations + 1) + 1)
    history["steps"] = 1000 * (np.arange(generations + 1) + 1) + len(algorithm)
    config = {
        "env_id": env,
        "algorithm": algorithm,
        "seed": trial,
        "trial": trial if trial_value is None else trial_value,
        "episodes": 5,
    }
    if held_out:
        config["held_out"] = {"episodes": HELD_OUT_EPISODES, "seed": 1, "candidate": 0}
    record = RunRecord(
        config=config,
        objective_names=[f"r{i}" for i in range(m)],
        front=fronts[generations],
        weights=np.zeros((POINTS, SPEC.n_weights)),
        policy=SPEC,
        history=history,
        history_fronts=fronts,
        held_out=held_out_front(env, algorithm, trial) if held_out else None,
    )
    folder = root / "runs" / env / algorithm / f"trial_{trial:02d}"
    return write_run(folder, record, figure=_touch)  # the run's own front.png is not under test


def _touch(record, folder):
    (folder / "front.png").write_bytes(b"")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    for env in ENVIRONMENTS:
        for algorithm in RADIUS:
            for trial in range(TRIALS):
                write_synthetic_run(root, env, algorithm, trial)
    return root


@pytest.fixture(scope="module")
def report(study, tmp_path_factory):
    """The report on training returns with the reference-front HV (the earlier definition)."""
    out = tmp_path_factory.mktemp("report") / "report"
    assert main(["report", str(study), "--out", str(out), *TRAINING]) == 0
    return out


@pytest.fixture(scope="module")
def default_report(study, tmp_path_factory):
    """The report with its defaults: held-out returns, HV normalised to the bounds."""
    out = tmp_path_factory.mktemp("default") / "report"
    assert main(["report", str(study), "--out", str(out)]) == 0
    return out


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_reference_fronts_are_the_non_dominated_union(report):
    for env, m in ENVIRONMENTS.items():
        with open(report / "reference_fronts" / f"{env}.csv", newline="") as handle:
            rows = list(csv.reader(handle))
        assert rows[0] == [f"r{i}" for i in range(m)]
        reference = np.array(rows[1:], dtype=float)
        expected = directions(m, seed=m) * RADIUS["nsga2"]
        assert sorted(map(tuple, np.round(reference, 9))) == sorted(
            map(tuple, np.round(expected, 9))
        )


def test_indicators_csv_has_every_generation_and_matches_pymoo(report):
    rows = read_rows(report / "indicators.csv")
    assert list(rows[0]) == ["env", "algorithm", "trial", "generation", "indicator", "value"]
    runs = len(ENVIRONMENTS) * len(RADIUS) * TRIALS
    assert len(rows) == runs * (GENERATIONS + 1) * 5  # HV, IGD+, GD+; EUM, cardinality
    assert {int(r["generation"]) for r in rows} == set(range(GENERATIONS + 1))
    value = {
        (r["env"], r["algorithm"], r["trial"], r["generation"], r["indicator"]): float(r["value"])
        for r in rows
    }
    for env, m in ENVIRONMENTS.items():
        reference = directions(m, seed=m) * RADIUS["nsga2"]
        final = (env, "nsga2", "0", str(GENERATIONS))
        assert value[(*final, "igd_plus")] == pytest.approx(0.0, abs=1e-9)
        assert value[(*final, "gd_plus")] == pytest.approx(0.0, abs=1e-9)
        # omopso at generation 1, rebuilt the way the synthetic run drew it.
        rng = np.random.default_rng([0, len("omopso"), m])
        front = None
        for g in range(2):
            radius = RADIUS["omopso"] * (0.5 + 0.5 * g / GENERATIONS)
            front = directions(m, seed=m) * (radius - 0.02 * rng.random())
        key = (env, "omopso", "0", "1")
        assert value[(*key, "igd_plus")] == pytest.approx(IGDPlus(-reference).do(-front), rel=1e-9)
        assert value[(*key, "gd_plus")] == pytest.approx(GDPlus(-reference).do(-front), rel=1e-9)
        expected_hv = HV(ref_point=np.ones(m)).do(1.0 - normalise(front, reference))
        assert value[(*key, "hv")] == pytest.approx(expected_hv, rel=1e-9)


def test_table_marks_and_arrows(report):
    # Each row's arrow says whether that row's algorithm beats the reference (OMOPSO-RL):
    # NSGA-II (best everywhere) ↑, MOEA/D (worst) ↓, the reference row none and tagged.
    markdown = (report / "table.md").read_text()
    rows = [line for line in markdown.splitlines() if line.startswith("|")]
    lines = [line for line in rows if "NSGA-II" in line]
    assert len(lines) == len(ENVIRONMENTS)
    assert all(line.count("**") == 6 and line.count("↑") == 3 for line in lines)
    moead = [line for line in rows if "MOEA/D" in line]
    assert all(line.count("↓") == 3 and "**" not in line for line in moead)
    omopso = [line for line in rows if "OMOPSO-RL" in line]
    assert all(line.count("_") >= 6 and not any(a in line for a in "↑↓↔") for line in omopso)
    assert all("OMOPSO-RL (reference)" in line for line in omopso)
    latex = (report / "table.tex").read_text()
    assert latex.count("\\textbf{") == 3 * len(ENVIRONMENTS)
    assert latex.count("\\textit{") == 3 * len(ENVIRONMENTS)
    assert latex.count("$\\uparrow$") == 3 * len(ENVIRONMENTS)
    assert "\\begin{tabular}" in latex and "\\end{tabular}" in latex
    table = read_rows(report / "table.csv")
    assert len(table) == len(ENVIRONMENTS) * len(RADIUS) * 3
    marks = {
        (r["env"], r["algorithm"], r["indicator"]): (r["mark"], r["row_vs_reference"])
        for r in table
    }
    assert marks[("mo-hopper-v5", "nsga2", "hv")] == ("best", "better")
    assert marks[("mo-hopper-v5", "omopso", "gd_plus")] == ("second", "")
    assert marks[("mo-swimmer-v5", "moead", "igd_plus")] == ("", "worse")
    assert {r["reference"] for r in table} == {"omopso"}


def test_summary_holds_ranks_tests_and_reference_fronts(report):
    summary = json.loads((report / "summary.json").read_text())
    for indicator in ("hv", "igd_plus", "gd_plus"):
        assert summary[indicator]["average_ranks"] == {"omopso": 2.0, "nsga2": 1.0, "moead": 3.0}
        assert summary[indicator]["friedman"]["statistic"] == pytest.approx(4.0)  # N = 2, k = 3
        cell = summary[indicator]["cells"]["mo-swimmer-v5"]["omopso"]
        assert cell["n"] == TRIALS and cell["std"] > 0
    assert summary["overall"]["n_blocks"] == 3 * len(ENVIRONMENTS)
    assert summary["n_runs"] == len(ENVIRONMENTS) * len(RADIUS) * TRIALS
    assert summary["reference_fronts"]["mo-hopper-v5"]["size"] == POINTS
    assert summary["skipped_runs"] == []
    curve = summary["evolution"]["curves"]["hv"]["mo-swimmer-v5"]["nsga2"]
    assert curve["generation"] == list(range(GENERATIONS + 1))
    assert curve["n"] == [TRIALS] * (GENERATIONS + 1)
    assert curve["mean"][-1] == pytest.approx(
        summary["hv"]["cells"]["mo-swimmer-v5"]["nsga2"]["mean"]
    )


def test_every_figure_is_written_and_linked(report):
    summary = json.loads((report / "summary.json").read_text())
    figures = summary["figures"]
    assert set(figures["fronts"]) == set(ENVIRONMENTS) == set(figures["evolution"])
    assert set(figures["cd"]) == {"hv", "igd_plus", "gd_plus", "overall"}
    page = (report / "index.html").read_text()
    stems = [s for group in figures.values() for s in group.values()]
    for stem in stems:
        for suffix in (".png", ".svg"):
            path = report / f"{stem}{suffix}"
            assert path.is_file() and path.stat().st_size > 1000, path
        assert f'src="{stem}.png"' in page
    assert (report / "figures" / "cd_overall.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    order = [page.index(s) for s in ("Figure 1.", "Figure 2.", "Table 1.", "Figure 3.")]
    assert order == sorted(order)
    assert "↓" in page and "Friedman" in page


def test_table_carries_each_tests_p_value_and_effect_size(report):
    # table.csv's a12_row of every non-reference cell equals the share of (row trial,
    # reference trial) pairs the row wins (ties half), counted here from final_indicators.csv;
    # the page shows it and the p-value as the cell's tooltip and in the table of tests.
    with open(report / "final_indicators.csv") as handle:
        finals = list(csv.DictReader(handle))
    with open(report / "table.csv") as handle:
        rows = list(csv.DictReader(handle))
    summary = json.loads((report / "summary.json").read_text())
    page = (report / "index.html").read_text()
    reference = summary["reference_algorithm"]
    checked = 0
    for row in rows:
        if row["algorithm"] == reference:
            assert row["p_value"] == row["a12_row"] == ""
            continue

        def values(algorithm, row=row):
            return [
                float(f["value"])
                for f in finals
                if (f["env"], f["indicator"], f["algorithm"], f["returns"])
                == (row["env"], row["indicator"], algorithm, row["returns"])
            ]

        sign = 1.0 if row["indicator"] == "hv" else -1.0
        pairs = [sign * (o - r) for r in values(reference) for o in values(row["algorithm"])]
        expected = (sum(d > 0 for d in pairs) + 0.5 * sum(d == 0 for d in pairs)) / len(pairs)
        assert float(row["a12_row"]) == pytest.approx(expected)
        p_value = float(row["p_value"])
        assert 0 < p_value <= 1
        shown = "< 0.001" if p_value < 0.001 else f"{p_value:.3f}"
        assert f'title="vs reference: p = {shown}, A12 = {expected:.2f}"' in page
        assert (row["row_vs_reference"] == "better") == (p_value < 0.05 and expected > 0.5)
        checked += 1
    assert checked > 0


def test_plot_functions_write_non_empty_files(tmp_path):
    rng = np.random.default_rng(0)
    written = plot_front(rng.random((8, 4)), ["a", "b", "c", "d"], tmp_path / "front")
    assert [p.suffix for p in written] == [".png", ".svg"]
    assert all(p.stat().st_size > 1000 for p in written)
    one = plot_front(rng.random((8, 2)), ["a", "b"], tmp_path / "front2.svg", title="t")
    assert one == [tmp_path / "front2.svg"] and one[0].read_text().lstrip().startswith("<?xml")
    with pytest.raises(ValueError):
        plot_front(rng.random((8, 3)), ["a", "b"], tmp_path / "bad.png")
    cd = plot_critical_difference(
        {"omopso": 2.1, "nsga2": 1.4, "moead": 2.5}, 1.9, tmp_path / "cd.png"
    )
    assert cd[0].stat().st_size > 1000


def test_corrupt_run_folders_are_skipped_with_a_warning(study, tmp_path, capsys):
    root = tmp_path / "study"
    shutil.copytree(study / "runs" / "mo-swimmer-v5", root / "runs" / "mo-swimmer-v5")
    broken = root / "runs" / "mo-swimmer-v5" / "omopso" / "trial_01"
    (broken / "history_fronts.csv").write_text("generation,r0\n0,not-a-number\n")
    warnings = []
    summary = build_report(root, tmp_path / "out", warn=warnings.append)
    assert len(warnings) == 1 and "trial_01" in warnings[0] and "corrupt" in warnings[0]
    assert summary["skipped_runs"][0]["path"] == str(broken)
    assert summary["hv"]["cells"]["mo-swimmer-v5"]["omopso"]["n"] == TRIALS - 1
    assert broken.is_dir() and (broken / "history_fronts.csv").is_file()  # nothing deleted
    assert "skipped" in (tmp_path / "out" / "index.html").read_text()


def test_runs_outside_a_study_and_single_trials(tmp_path):
    root = tmp_path / "runs"
    for algorithm in ("omopso", "nsga2"):
        write_synthetic_run(
            root, "deep-sea-treasure-v0", algorithm, 3, generations=1, trial_value=None
        )
    config = root / "runs" / "deep-sea-treasure-v0" / "omopso" / "trial_03" / "config.json"
    data = json.loads(config.read_text())
    data["trial"] = None
    config.write_text(json.dumps(data))
    summary = build_report(root, tmp_path / "out", x_axis="evaluations", warn=print)
    cells = summary["hv"]["cells"]["deep-sea-treasure-v0"]
    assert cells["nsga2"]["vs_reference"] is None and cells["omopso"]["n"] == 1
    assert summary["trials"]["deep-sea-treasure-v0"]["omopso"] == ["seed3"]
    assert summary["evolution"]["curves"]["hv"]["deep-sea-treasure-v0"]["nsga2"]["x"] == [
        10.0,
        20.0,
    ]
    steps = build_report(root, tmp_path / "steps", x_axis="steps", warn=print)
    assert steps["evolution"]["curves"]["hv"]["deep-sea-treasure-v0"]["omopso"]["x"] == [
        1006.0,
        2006.0,
    ]


def test_an_interim_report_of_the_first_trials_is_the_report_of_those_runs(study, tmp_path):
    first = tmp_path / "first"  # the study as it stood after its first two trials
    shutil.copytree(study, first, ignore=shutil.ignore_patterns("trial_02", "trial_03"))
    assert main(["report", str(study), "--out", str(tmp_path / "interim"), "--trials", "2"]) == 0
    assert main(["report", str(first), "--out", str(tmp_path / "whole")]) == 0
    interim, whole = tmp_path / "interim", tmp_path / "whole"
    for name in ("table.csv", "table_utility.csv", "ranks.md", "final_indicators.csv"):
        assert (interim / name).read_bytes() == (whole / name).read_bytes(), name
    summary = json.loads((interim / "summary.json").read_text())
    assert summary["n_runs"] == len(ENVIRONMENTS) * len(RADIUS) * 2
    command = json.loads((interim / "provenance.json").read_text())["report"]["command"]
    assert command.endswith("--trials 2")


def test_user_mistakes_raise_one_line_errors(study, tmp_path, capsys):
    with pytest.raises(UserError, match="no run folders"):
        build_report(tmp_path, tmp_path / "out")
    with pytest.raises(UserError, match="no such directory"):
        build_report(tmp_path / "absent", tmp_path / "out")
    only_broken = tmp_path / "broken"
    (only_broken / "run").mkdir(parents=True)
    (only_broken / "run" / "config.json").write_text("{")
    with pytest.raises(UserError, match="no readable run folders"):
        build_report(only_broken, tmp_path / "out", warn=lambda message: None)
    occupied = tmp_path / "occupied"
    occupied.mkdir()
    (occupied / "keep.txt").write_text("mine")
    assert main(["report", str(study), "--out", str(occupied)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--force" in err and "\n" not in err
    assert (occupied / "keep.txt").read_text() == "mine"


def test_stats_on_the_reports_indicators_reproduces_its_statistics(report, tmp_path):
    out = tmp_path / "stats.json"
    assert main(["stats", str(report / "indicators.csv"), "--out", str(out)]) == 0
    alone = json.loads(out.read_text())
    full = json.loads((report / "summary.json").read_text())
    for key in ("algorithms", "environments", "hv", "igd_plus", "gd_plus", "overall"):
        assert alone[key] == full[key]


def test_table_prints_mean_and_std_to_the_same_decimals_per_indicator(report):
    env = None
    decimals: dict[tuple[str, int], set[int]] = {}
    lines = (report / "table.md").read_text().splitlines()
    for line in lines[lines.index("| --- | --- | --- | --- | --- |") + 1 :]:
        columns = [c.strip() for c in line.strip("|").split("|")]
        env = columns[0] or env
        for k, cell in enumerate(columns[2:]):
            mean, std = re.fullmatch(r"[*_]*(-?\d+\.?(\d*)) ± (-?\d+\.?(\d*))[*_]*.*", cell).group(
                2, 4
            )
            assert len(mean) == len(std), cell
            decimals.setdefault((env, k), set()).add(len(mean))
    assert all(len(found) == 1 for found in decimals.values())  # one precision per block
    # HV's largest mean on mo-hopper-v5 is about 0.2 (four decimals), IGD+'s about 1 (three).
    assert decimals[("mo-hopper-v5", 0)] == {4} and decimals[("mo-hopper-v5", 1)] == {3}


def test_table_decimals_follow_the_largest_mean():
    summary = {
        "indicators": ["hv", "igd_plus"],
        "hv": {"cells": {"e": {"a": {"mean": 0.1881}, "b": {"mean": 0.05}}}},
        "igd_plus": {"cells": {"e": {"a": {"mean": 18.77}}, "f": {"a": {"mean": -1877.2}}}},
    }
    assert table_decimals(summary) == {("e", "hv"): 4, ("e", "igd_plus"): 2, ("f", "igd_plus"): 0}
    assert cell_text({"mean": 18.77, "std": 27.0}, 2) == "18.77 ± 27.00"
    assert cell_text({"mean": 0.1881, "std": 0.1}, 4) == "0.1881 ± 0.1000"
    assert cell_text({"mean": 0.5, "std": None}, 3) == "0.500"


def test_evolution_band_is_the_interquartile_range_inside_the_indicators_range(report):
    hv = [0.0, 0.0, 0.0, 0.9]  # mean - std < 0, a value HV cannot take
    rows = [("e", "a", str(t), 0, "hv", v) for t, v in enumerate(hv)]
    curve = evolution_curves(rows, [])["hv"]["e"]["a"]
    assert curve["mean"][0] - curve["std"][0] < 0
    assert curve["q1"] == [0.0] and curve["median"] == [0.0]
    assert curve["q3"] == [pytest.approx(np.percentile(hv, 75))] and curve["q3"][0] <= 1
    summary = json.loads((report / "summary.json").read_text())
    assert "interquartile" in summary["evolution"]["band"]
    assert "interquartile" in (report / "index.html").read_text()
    values = read_rows(report / "indicators.csv")
    for env in ENVIRONMENTS:
        curve = summary["evolution"]["curves"]["hv"][env]["omopso"]
        final = [
            float(r["value"])
            for r in values
            if (r["env"], r["algorithm"], r["indicator"], r["generation"])
            == (env, "omopso", "hv", str(GENERATIONS))
        ]
        assert curve["median"][-1] == pytest.approx(np.median(final))
        assert 0 <= curve["q1"][-1] <= curve["median"][-1] <= curve["q3"][-1] <= 1


def test_evolution_marks_each_point_of_a_curve_of_few_measurements(tmp_path, monkeypatch):
    # PGMORL measures its front in three rounds: a bare line between them would read as data.
    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or [])
    sparse, dense = np.arange(plots.SPARSE_CURVE), np.arange(plots.SPARSE_CURVE + 1)
    curves = {"hv": {"pgmorl": (sparse,) * 4, "omopso": (dense,) * 4}}
    plots.plot_indicator_evolution(curves, tmp_path / "evolution", xlabel="steps")
    lines = {line.get_label(): line for line in figures[0].axes[0].get_lines()}
    assert lines["PGMORL"].get_marker() == "o"
    assert lines["OMOPSO-RL"].get_marker() in (None, "None", "")


# --- held-out returns (the default) and the HV normalised to the bounds of every final set ----


def test_default_report_uses_held_out_returns_and_says_so(default_report):
    summary = json.loads((default_report / "summary.json").read_text())
    assert summary["returns"] == "held-out" and summary["held_out_episodes"] == HELD_OUT_EPISODES
    assert summary["hv_normalisation"]["method"] == "bounds"
    assert summary["hv_normalisation"]["reference_point"] == 1.1
    # on held-out returns omopso (radius 1.4) beats nsga2 (1.2): the order of training flips
    for indicator in ("hv", "igd_plus", "gd_plus"):
        assert summary[indicator]["average_ranks"] == {"omopso": 1.0, "nsga2": 2.0, "moead": 3.0}
    cells = summary["hv"]["cells"]["mo-swimmer-v5"]
    assert cells["omopso"]["mark"] == "best" and cells["nsga2"]["vs_reference"] == "better"
    page = (default_report / "index.html").read_text()
    assert f"re-evaluated on {HELD_OUT_EPISODES} held-out episodes" in page
    assert "Figure 2 shows training returns" in page and "reference point 1.1" in page
    assert (default_report / "table.md").read_text().startswith("Held-out returns: ")
    assert "% Held-out returns: " in (default_report / "table.tex").read_text()
    assert {r["returns"] for r in read_rows(default_report / "table.csv")} == {"held-out"}
    finals = read_rows(default_report / "final_indicators.csv")
    assert {r["returns"] for r in finals} == {"held-out"}
    # Table 1's three, Table 2's two and the absolute HV at the declared reference point
    assert len(finals) == len(ENVIRONMENTS) * len(RADIUS) * TRIALS * 6
    # the evolution stays on training returns, against the training reference front
    assert summary["evolution"]["returns"] == "training"
    for env, m in ENVIRONMENTS.items():
        with open(default_report / "reference_fronts" / "training" / f"{env}.csv") as handle:
            training = np.array(list(csv.reader(handle))[1:], dtype=float)
        np.testing.assert_allclose(
            sorted(map(tuple, training)), sorted(map(tuple, directions(m, m) * 2.0))
        )


def test_held_out_indicators_by_hand(default_report):
    """HV of a held-out final set, recomputed with pymoo from the bounds of every final set."""
    env, m = "mo-hopper-v5", 3
    finals = {
        (a, t): held_out_front(env, a, t) for a in RADIUS for t in range(TRIALS)
    }  # on a sphere: every point non-dominated
    points = np.vstack(list(finals.values()))
    best, worst = points.max(axis=0), points.min(axis=0)
    summary = json.loads((default_report / "summary.json").read_text())
    stored = summary["hv_normalisation"]["bounds"][env]
    np.testing.assert_allclose(stored["best"], best)
    np.testing.assert_allclose(stored["worst"], worst)
    np.testing.assert_allclose(stored["reference_point"], worst - 0.1 * (best - worst))
    values = {
        (r["algorithm"], r["trial"], r["indicator"]): float(r["value"])
        for r in read_rows(default_report / "final_indicators.csv")
        if r["env"] == env
    }
    # the reference front: the omopso trial with the largest radius (the least noise)
    reference = max((finals[("omopso", t)] for t in range(TRIALS)), key=lambda f: f[0] @ f[0])
    for (algorithm, trial), front in finals.items():
        scaled = (best - front) / (best - worst)
        expected = HV(ref_point=np.full(m, 1.1)).do(scaled) / 1.1**m
        assert values[(algorithm, str(trial), "hv")] == pytest.approx(expected, rel=1e-9)
        assert values[(algorithm, str(trial), "igd_plus")] == pytest.approx(
            IGDPlus(-reference).do(-front), rel=1e-9
        )
    # every final set lies within the bounds: none scores 0, moead's included
    assert min(v for (a, t, i), v in values.items() if i == "hv") > 0.0


def test_stats_on_final_indicators_reproduce_the_default_reports_statistics(
    default_report, tmp_path
):
    out = tmp_path / "stats.json"
    assert main(["stats", str(default_report / "final_indicators.csv"), "--out", str(out)]) == 0
    alone = json.loads(out.read_text())
    full = json.loads((default_report / "summary.json").read_text())
    for key in ("algorithms", "environments", "hv", "igd_plus", "gd_plus", "overall"):
        assert alone[key] == full[key]


def test_training_returns_keep_the_earlier_report(report):
    summary = json.loads((report / "summary.json").read_text())
    assert summary["returns"] == "training" and summary["held_out_episodes"] is None
    assert summary["hv_normalisation"]["method"] == "reference-front"
    assert (report / "table.md").read_text().startswith("Training returns: ")
    assert not (report / "reference_fronts" / "training").exists()
    assert "Training returns: each run" in (report / "index.html").read_text()


def test_training_returns_with_bounds_match_the_last_generation(study, tmp_path):
    summary = build_report(study, tmp_path / "out", returns="training", warn=print)
    rows = read_rows(tmp_path / "out" / "indicators.csv")
    finals = read_rows(tmp_path / "out" / "final_indicators.csv")
    last = {
        (r["env"], r["algorithm"], r["trial"], r["indicator"]): r["value"]
        for r in rows
        if int(r["generation"]) == GENERATIONS
    }
    # the absolute HV at a declared point is a final indicator only (no per-generation rows)
    assert {
        (r["env"], r["algorithm"], r["trial"], r["indicator"]): r["value"]
        for r in finals
        if r["indicator"] != "hv_abs"
    } == last
    # nsga2's training fronts are the reference front and score best; moead's, at half its
    # radius, still score above 0
    cells = summary["hv"]["cells"]["mo-swimmer-v5"]
    assert cells["nsga2"]["mark"] == "best" and cells["moead"]["mean"] > 0.0


def test_missing_held_out_returns_say_how_to_add_them(tmp_path, capsys):
    root = tmp_path / "old study"
    for algorithm in ("omopso", "nsga2"):
        for trial in range(2):
            write_synthetic_run(root, "mo-swimmer-v5", algorithm, trial, held_out=False)
    assert main(["report", str(root), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "4 of 4 runs" in err and "have no held-out returns" in err
    assert f"`omopso-rl held-out '{root}' --held-out-episodes 10`" in err
    assert "--returns training" in err
    assert not (tmp_path / "r").exists()
    assert main(["report", str(root), "--out", str(tmp_path / "r"), "--returns", "training"]) == 0
    # held-out returns over different numbers of episodes are not mixed
    write_synthetic_run(root, "mo-swimmer-v5", "moead", 0)
    config = root / "runs" / "mo-swimmer-v5" / "moead" / "trial_00" / "config.json"
    with pytest.raises(UserError, match="4 of 5 runs"):
        build_report(root, tmp_path / "r2")
    for algorithm in ("omopso", "nsga2"):
        for trial in range(2):
            write_synthetic_run(root / "more", "mo-swimmer-v5", algorithm, trial + 5)
    data = json.loads(config.read_text())
    data["held_out"]["episodes"] = 3
    config.write_text(json.dumps(data))
    shutil.rmtree(root / "runs" / "mo-swimmer-v5" / "omopso")
    shutil.rmtree(root / "runs" / "mo-swimmer-v5" / "nsga2")
    with pytest.raises(UserError, match=r"different numbers of episodes \(3, 7\).*--force"):
        build_report(root, tmp_path / "r2")


def test_a_diverged_final_set_does_not_squash_the_others(study, tmp_path):
    base = build_report(study, tmp_path / "base", warn=print)
    root = tmp_path / "study"
    shutil.copytree(study / "runs", root / "runs")
    # one more nsga2 trial whose every policy diverged on a held-out episode (1 of 7)
    folder = write_synthetic_run(root, "mo-swimmer-v5", "nsga2", TRIALS)
    diverged = (-1e6 + 6 * directions(2, 2) * 2.0) / HELD_OUT_EPISODES
    (folder / "held_out.csv").write_text(
        "r0,r1\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in diverged)
    )
    summary = build_report(root, tmp_path / "with", warn=print)
    bounds = summary["hv_normalisation"]["bounds"]["mo-swimmer-v5"]
    assert bounds == {
        **base["hv_normalisation"]["bounds"]["mo-swimmer-v5"],
        "diverged_points_left_out": POINTS,
    }
    for algorithm in ("omopso", "moead"):
        assert summary["hv"]["cells"]["mo-swimmer-v5"][algorithm]["mean"] == pytest.approx(
            base["hv"]["cells"]["mo-swimmer-v5"][algorithm]["mean"]
        )
    values = read_rows(tmp_path / "with" / "final_indicators.csv")
    hv = {(r["algorithm"], r["trial"]): float(r["value"]) for r in values if r["indicator"] == "hv"}
    assert hv[("nsga2", str(TRIALS))] == 0.0


def test_report_arrows_follow_the_chosen_reference(study, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(study), "--out", str(out), "--reference", "nsga2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference_algorithm"] == "nsga2"
    for cells in summary["hv"]["cells"].values():
        assert cells["nsga2"]["vs_reference"] is None
        assert cells["omopso"]["vs_reference"] in ("better", "worse", "tie")
    assert "significantly better than NSGA-II" in (out / "index.html").read_text()
    assert "significantly better than NSGA-II" in (out / "table.tex").read_text()
    assert "NSGA-II (reference)" in (out / "table.md").read_text()


def test_sample_efficiency_finds_the_first_generation_that_reaches_the_target():
    def curve(means, steps):
        return {"generation": list(range(len(means))), "x": steps, "mean": means}

    hv = {
        "e": {
            "omopso": curve([0.1, 0.3, 0.5], [100.0, 200.0, 400.0]),
            "fast": curve([0.2, 0.5, 0.7], [50.0, 100.0, 150.0]),  # reaches 0.5 at 100 steps
            "slow": curve([0.1, 0.2, 0.4], [100.0, 200.0, 300.0]),  # never reaches 0.5
        },
        "f": {"fast": curve([0.9], [10.0])},  # no baseline: no row
    }
    rows = {r["algorithm"]: r for r in sample_efficiency(hv, "omopso")}
    assert set(rows) == {"fast", "slow"}
    assert rows["fast"]["target_hv"] == 0.5 and rows["fast"]["baseline_steps"] == 400.0
    assert rows["fast"]["generation"] == 1 and rows["fast"]["steps"] == 100.0
    assert rows["fast"]["fraction"] == pytest.approx(0.25)
    assert rows["slow"]["steps"] is None and rows["slow"]["fraction"] is None
    assert rows["slow"]["final_hv"] == 0.4
    table = efficiency_markdown(list(rows.values()))
    assert "| 0.25 |" in table and "not reached (final 0.4000)" in table


def test_report_writes_the_sample_efficiency_against_its_reference(default_report):
    summary = json.loads((default_report / "summary.json").read_text())
    rows = summary["sample_efficiency"]
    assert {(r["env"], r["algorithm"]) for r in rows} == {
        (env, a) for env in ENVIRONMENTS for a in ("nsga2", "moead")
    }
    assert all(r["baseline"] == "omopso" for r in rows)
    with open(default_report / "sample_efficiency.csv") as handle:
        assert len(list(csv.DictReader(handle))) == len(rows)
    assert "Sample efficiency" in (default_report / "index.html").read_text()


def test_ranks_markdown_holds_the_summarys_ranks_and_tests(default_report):
    summary = json.loads((default_report / "summary.json").read_text())
    lines = (default_report / "ranks.md").read_text().splitlines()
    assert lines[0].split(" | ")[-1] == "Overall |"
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[1:] for line in lines[2:]}
    for algorithm, rank in summary["overall"]["average_ranks"].items():
        assert float(rows[display_name(algorithm)][-1].rstrip(" |")) == pytest.approx(
            rank, abs=0.005
        )
    assert "Friedman p-value" in rows and "Nemenyi CD" in rows
