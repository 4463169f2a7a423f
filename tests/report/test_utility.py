"""EUM and cardinality: hand-made fronts, morl-baselines' own functions, and the report's Table 2.

The report part runs a real (tiny) study of two algorithms on deep-sea-treasure-v0 and checks
every run's EUM against morl-baselines' ``expected_utility`` with
``equally_spaced_weights(m, 50)`` on the same held-out final set (skipped where the ``morl``
extra is not installed; the hand-made checks always run).
"""

from __future__ import annotations

import csv
import json
from importlib import resources

import numpy as np
import pytest
from pymoo.util.ref_dirs import get_reference_directions

from omopso_rl.analysis.indicators import (
    SHIPPED_WEIGHTS,
    cardinality,
    expected_utility,
    make_shipped_weights,
    non_dominated_points,
    utility_indicators,
    utility_weights,
    weights_csv,
)
from omopso_rl.cli import main
from omopso_rl.report.legend import better_sentence
from omopso_rl.run.folder import load_run

try:
    from morl_baselines.common.performance_indicators import expected_utility as morl_eum
    from morl_baselines.common.weights import equally_spaced_weights
except ImportError:  # the optional `morl` extra
    morl_eum = equally_spaced_weights = None

needs_morl = pytest.mark.skipif(morl_eum is None, reason="morl-baselines is not installed")


def test_eum_by_hand():
    weights = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    front = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert expected_utility(front, weights) == pytest.approx((1 + 1 + 0.5) / 3, rel=1e-12)
    knee = np.vstack([front, [[0.8, 0.8]]])  # better for the balanced weight only
    assert expected_utility(knee, weights) == pytest.approx((1 + 1 + 0.8) / 3, rel=1e-12)
    # a dominated point changes nothing; a non-finite row is left out
    more = np.vstack([knee, [[0.1, 0.1]], [[np.nan, 5.0]]])
    assert expected_utility(more, weights) == expected_utility(knee, weights)
    assert np.isnan(expected_utility(np.empty((0, 2)), weights))


@pytest.mark.slow  # the default weights: pymoo's Riesz s-energy optimisation, seconds each
def test_eum_of_one_point_is_its_mean_weighted_return():
    point = np.array([[2.0, -3.0, 5.0]])
    weights = utility_weights(3)
    assert expected_utility(point) == pytest.approx(float((weights @ point[0]).mean()), rel=1e-12)
    assert utility_indicators(point) == {"eum": expected_utility(point), "cardinality": 1.0}


def test_cardinality_counts_distinct_non_dominated_points():
    points = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.2], [0.5, 0.2], [0.0, 0.0], [np.inf, 1]])
    assert cardinality(points) == 3
    assert cardinality(np.empty((0, 2))) == 0


@pytest.mark.slow
@pytest.mark.parametrize("m", [*SHIPPED_WEIGHTS, 9])
def test_weights_are_fifty_riesz_energy_directions_with_seed_42(m):
    weights = utility_weights(m)
    assert weights.shape == (50, m)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(weights >= 0)
    # the shipped sets are pymoo's; its optimisation may differ in the last bits on another CPU
    pymoo = get_reference_directions("energy", m, 50, seed=42)
    np.testing.assert_allclose(weights, pymoo, rtol=0, atol=1e-9)


def test_the_shipped_weight_files_are_what_make_eum_weights_writes(tmp_path):
    # the writer's format is the shipped files' byte for byte; pymoo's numbers to 1e-9
    for m in SHIPPED_WEIGHTS:
        shipped = resources.files("omopso_rl").joinpath(f"data/eum_weights_{m}.csv")
        assert weights_csv(utility_weights(m)) == shipped.read_text(encoding="utf-8")
    (written,) = make_shipped_weights(tmp_path / "data", objectives=[3])
    lines = written.read_text(encoding="utf-8").splitlines()
    assert written.name == "eum_weights_3.csv" and lines[0] == "w1,w2,w3" and len(lines) == 51
    remade = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(remade, utility_weights(3), rtol=0, atol=1e-9)


def test_eum_sums_each_weighted_return_one_objective_at_a_time():
    # the same bits whatever the order of the points or of the weights: no BLAS kernel decides
    rng = np.random.default_rng(7)
    front, weights = rng.normal(size=(30, 3)) * 100, rng.dirichlet(np.ones(3), size=50)
    exact = np.mean(np.max(weights @ front.T, axis=1))
    value = expected_utility(front, weights)
    assert value == pytest.approx(exact, rel=1e-12)
    assert expected_utility(front[::-1], weights[::-1]) == value


@pytest.mark.slow
@pytest.mark.morl
@needs_morl
@pytest.mark.parametrize("m", [2, 3, 4])
def test_eum_equals_morl_baselines(m):
    np.testing.assert_allclose(
        utility_weights(m), np.array(equally_spaced_weights(m, 50)), rtol=0, atol=1e-9
    )
    rng = np.random.default_rng(m)
    for size in (1, 5, 40):
        front = non_dominated_points(rng.normal(scale=10.0, size=(size, m)) + 3.0)
        expected = morl_eum(list(front), weights_set=equally_spaced_weights(m, 50))
        assert expected_utility(front) == pytest.approx(expected, rel=1e-9)


@pytest.fixture(scope="module")
def study_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("utility")
    study = root / "study.toml"
    study.write_text(
        "[study]\nseed = 5\nenvironments = ['deep-sea-treasure-v0']\n"
        "algorithms = ['omopso', 'cmaes-ws']\ntrials = 2\n"
        "[run]\npop_size = 4\ngenerations = 1\nepisodes = 1\nmax_episode_steps = 20\n"
        "held_out_episodes = 2\n"
    )
    out, report = root / "out", root / "report"
    assert main(["study", str(study), "--out", str(out), "--quiet"]) == 0
    assert main(["report", str(out), "--out", str(report)]) == 0
    return out, report


def _rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_report_eum_is_morl_baselines_on_every_run(study_report):
    out, report = study_report
    rows = _rows(report / "final_indicators.csv")
    eum = {(r["algorithm"], r["trial"]): float(r["value"]) for r in rows if r["indicator"] == "eum"}
    count = {
        (r["algorithm"], r["trial"]): float(r["value"])
        for r in rows
        if r["indicator"] == "cardinality"
    }
    assert len(eum) == len(count) == 4
    assert {r["returns"] for r in rows} == {"held-out"}
    for folder in sorted((out / "runs").glob("*/*/trial_*")):
        record = load_run(folder)
        key = (record.config["algorithm"], str(record.config["trial"]))
        final = non_dominated_points(record.held_out)  # the report's held-out final set
        assert count[key] == len(final)
        m = final.shape[1]
        direct = float(np.mean(np.max(utility_weights(m) @ final.T, axis=1)))
        assert eum[key] == pytest.approx(direct, rel=1e-9)
        if morl_eum is not None:
            expected = morl_eum(list(final), weights_set=equally_spaced_weights(m, 50))
            assert eum[key] == pytest.approx(expected, rel=1e-9)


@pytest.mark.slow
def test_report_has_table_2_with_the_statistics_of_table_1(study_report):
    _, report = study_report
    summary = json.loads((report / "summary.json").read_text())
    assert summary["indicators"] == ["hv", "igd_plus", "gd_plus"]  # Table 1 unchanged
    utility = summary["utility"]
    # Table 2: EUM, cardinality and the HV at the declared reference point (docs/report.md)
    assert utility["indicators"] == ["eum", "cardinality", "hv_abs"]
    assert utility["returns"] == "held-out" and utility["eum_weights"]["n_weights"] == 50
    final = _rows(report / "final_indicators.csv")
    for algorithm in ("omopso", "cmaes-ws"):
        values = [
            float(r["value"])
            for r in final
            if r["indicator"] == "eum" and r["algorithm"] == algorithm
        ]
        cell = utility["eum"]["cells"]["deep-sea-treasure-v0"][algorithm]
        assert cell["mean"] == pytest.approx(np.mean(values), rel=1e-12)
        assert cell["std"] == pytest.approx(np.std(values, ddof=1), rel=1e-9, abs=1e-12)
    assert utility["eum"]["cells"]["deep-sea-treasure-v0"]["cmaes-ws"]["arrow"] in "↑↓↔"
    table = (report / "table_utility.md").read_text()
    assert "| Environment | Algorithm | EUM | Cardinality |" in table
    assert "CMA-ES-WS" in table and "HV" not in table.split("\n\n")[-1]
    assert "Better means higher EUM, Cardinality and HV at r." in table
    assert "IGD+" not in table and "Better means higher HV" in (report / "table.md").read_text()
    assert "EUM" not in (report / "table.md").read_text()
    csv_rows = _rows(report / "table_utility.csv")
    assert {r["indicator"] for r in csv_rows} == {"eum", "cardinality", "hv_abs"}
    assert "Cardinality" in (report / "ranks_utility.md").read_text()
    page = (report / "index.html").read_text()
    assert "Table 2. Expected utility and cardinality" in page
    weights = np.loadtxt(
        report / "eum_weights" / "deep-sea-treasure-v0.csv", delimiter=",", skiprows=1
    )
    np.testing.assert_array_equal(weights, utility_weights(2))
    indicators = _rows(report / "indicators.csv")
    generations = {
        (r["algorithm"], r["trial"], r["generation"]) for r in indicators if r["indicator"] == "eum"
    }
    assert len(generations) == 4 * 2  # every generation of every run, on training returns


def test_the_legend_says_which_way_is_better_for_its_own_indicators():
    assert better_sentence(["hv", "igd_plus", "gd_plus"]) == (
        "Better means higher HV, lower IGD+ and GD+."
    )
    assert better_sentence(["eum", "cardinality"]) == "Better means higher EUM and Cardinality."
    assert better_sentence(["igd_plus"]) == "Better means lower IGD+."
    assert better_sentence([]) == ""
