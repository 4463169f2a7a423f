"""Sensitivity analysis: the file and its checks, test problems, the jobs, resume, the indices."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from pymoo.problems import get_problem
from serial_executor import SerialExecutor

from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.jobs.executors import LocalExecutor
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.sensitivity import build, load, parse, run_sensitivity

pytestmark = pytest.mark.slow  # runs sensitivity analyses

# Only the swarm size can matter: with no generation after the first, a run's result is its
# initial swarm, which inertia, c1 and the mutation never touch. More particles drawn at random
# in ZDT1's box give a better front, so Morris must rank pop_size first, the others near zero
# (not exactly zero: each run has a seed of its own; over seeds 5-7 they stay below 0.16 of
# pop_size's μ*). Two levels: every step spans the whole range.
ONE_THAT_MATTERS = """
[sensitivity]
name = "one-that-matters"
seed = 5
algorithms = ["omopso"]
environments = ["zdt1"]
replicates = 4
trajectories = 5
levels = 2

[run]
generations = 0

[parameters]
pop_size = [16, 1024]
inertia.start = [0.1, 0.9]
mutation_probability = [0.0, 0.3]
"""

# Small but real: both OMOPSO variants on ZDT1, a few generations each.
SMALL = """
[sensitivity]
name = "small"
seed = 9
algorithms = ["omopso", "omopso-plus"]
environments = ["zdt1"]
replicates = 1
trajectories = 2

[run]
evaluations = 200

[parameters]
pop_size = [10, 20]
inertia.end = [0.0, 0.4]
c2 = [1.0, 2.0]
"""


def write(tmp_path: Path, text: str, name: str = "sensitivity.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def small_reference(tmp_path_factory) -> Path:
    """SMALL run serially: the results every other way of running it must give."""
    folder = tmp_path_factory.mktemp("small")
    source = write(folder, SMALL)
    result = run_sensitivity(load(source), folder / "out", executor=SerialExecutor(), quiet=True)
    assert result.ok and result.summary is not None
    return folder / "out"


# --------------------------------------------------------------------------------------------
# Test problems by name


def test_a_test_problem_run_holds_its_decision_vectors_and_their_objectives(tmp_path):
    record = run_spec(RunSpec(env_id="zdt1", pop_size=10, generations=5, seed=3))
    write_run(tmp_path / "run", record)
    loaded = load_run(tmp_path / "run")
    assert loaded.policy is None and loaded.held_out is None
    assert loaded.config["objective_sense"] == "minimise"
    assert "hidden" not in loaded.config and "held_out" not in loaded.config
    assert loaded.objective_names == ["f1", "f2"]
    assert loaded.weights.shape[1] == 30
    # front.csv is ZDT1 itself, evaluated at the stored decision vectors
    expected = get_problem("zdt1").evaluate(loaded.weights, return_values_of=["F"])
    np.testing.assert_allclose(loaded.front, expected, rtol=0, atol=1e-12)
    assert loaded.history["evaluations"][-1] == 60 and loaded.history["steps"][-1] == 0


def test_run_command_takes_a_test_problem(tmp_path, capsys):
    out = tmp_path / "zdt4"
    assert main(["run", "--env", "zdt4", "--generations", "3", "--quiet", "--out", str(out)]) == 0
    assert "80 evaluations" in capsys.readouterr().out
    assert load_run(out).weights.shape[1] == 10


# --------------------------------------------------------------------------------------------
# The file


def test_parameters_address_options_and_elements_of_pairs(tmp_path):
    text = SMALL.replace("c2 = [1.0, 2.0]", "c2 = [1.0, 2.0]\ninertia.start = [0.3, 0.9]")
    sensitivity = load(write(tmp_path, text))
    # (TOML gathers the dotted keys of one table: inertia's two elements come together)
    assert sensitivity.names == ["pop_size", "inertia.end", "inertia.start", "c2"]
    assert sensitivity.pairs["omopso"]["inertia"] == [0.5, 0.1]
    pop_size, options = sensitivity.options_at("omopso-plus", [13.6, 0.2, 0.7, 1.25])
    assert pop_size == 14  # an integer parameter is rounded
    assert options == {"inertia": [0.7, 0.2], "c2": 1.25}  # a scalar c2 replaces plus's range
    job = sensitivity.jobs()[0]
    spec = sensitivity.spec(job)
    assert spec.generations == 200 // spec.pop_size - 1  # the budget in evaluations
    assert spec.seed == job.seed and spec.trial == job.replicate


def test_the_design_is_salib_morris_with_its_seed(tmp_path):
    from SALib.sample import morris

    from omopso_rl.core.seeding import derive_seed

    sensitivity = load(write(tmp_path, SMALL))
    expected = morris.sample(
        sensitivity.salib_problem, 2, num_levels=4, seed=derive_seed(9, "design")
    )
    np.testing.assert_array_equal(sensitivity.design, expected)
    assert len(sensitivity.jobs()) == (3 + 1) * 2 * 2


BAD = [
    ("parameters]\n", "is not valid TOML"),
    ('environments = ["zdt1"]', 'environments = ["zdt9"]', "unknown environment id 'zdt9'"),
    ("c2 = [1.0, 2.0]", "swarm = [1.0, 2.0]", "unknown option 'swarm'"),
    ("c2 = [1.0, 2.0]", "mutation_probability = [0.0, 1.5]", "refuses its high end 1.5"),
    ("c2 = [1.0, 2.0]", "c2 = [-1.0, 2.0]", "refuses its low end -1"),
    ("pop_size = [10, 20]", "pop_size = [10.2, 10.8]", "holds no integer"),
    ("pop_size = [10, 20]", "pop_size = [1, 20]", "pop_size must be at least 2"),
    ("pop_size = [10, 20]", "pop_size = [10, 400]", "exceeds the budget of 200"),
    ("c2 = [1.0, 2.0]", "mutation_probability.start = [0.0, 0.2]", "is not a pair"),
    ("c2 = [1.0, 2.0]", "inertia.middle = [0.0, 0.2]", "NAME.start or NAME.end"),
    ("c2 = [1.0, 2.0]", "c2 = [2.0, 1.0]", "low < high"),
    ("c2 = [1.0, 2.0]", "c2 = [1.0]", "must be a range [low, high]"),
    ("c2 = [1.0, 2.0]", 'c1 = [0.1, 0.2]\n"c1.low" = [0.2, 0.3]', "whole and by element"),
    ("trajectories = 2", 'trajectories = 2\nmethod = "fast"', "unknown method 'fast'"),
    ("trajectories = 2", 'method = "sobol"\nsamples = 6', "power of two"),
    ("trajectories = 2", "trajectories = 2\nrounds = 3", "unknown key sensitivity.rounds"),
    ('algorithms = ["omopso", "omopso-plus"]', 'algorithms = ["pso"]', "unknown algorithm 'pso'"),
    ('algorithms = ["omopso", "omopso-plus"]', 'algorithms = ["pgmorl"]', "trains on its own"),
    ("evaluations = 200", "evaluations = 200\ngenerations = 3", "both generations and evaluations"),
    ("[run]", "[environments.zdt2]\ngenerations = 3\n[run]", "not in sensitivity.environments"),
]


@pytest.mark.parametrize("edit", BAD, ids=[b[-1] for b in BAD])
def test_bad_files_are_one_line_errors_before_any_run(tmp_path, capsys, edit):
    *change, message = edit
    text = textwrap.dedent(SMALL)
    text = text + change[0] if len(change) == 1 else text.replace(*change)
    source = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["sensitivity", str(source), "--out", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and message in error, error
    assert not out.exists()


def test_a_folder_with_other_settings_is_refused(small_reference, tmp_path):
    other = build(parse(textwrap.dedent(SMALL).replace("seed = 9", "seed = 10")), "other.toml")
    with pytest.raises(UserError, match="other settings.*seed: 10 here, 9 there"):
        run_sensitivity(other, small_reference, executor=SerialExecutor(), quiet=True)


# --------------------------------------------------------------------------------------------
# The analysis


def test_morris_ranks_first_the_only_parameter_that_matters(tmp_path):
    source = write(tmp_path, ONE_THAT_MATTERS)
    out = tmp_path / "out"
    result = run_sensitivity(load(source), out, executor=SerialExecutor(), quiet=True)
    assert result.ok
    rows = read_csv(out / "sensitivity.csv")
    for response in ("hv", "igd_plus"):
        mu_star = {r["parameter"]: float(r["mu_star"]) for r in rows if r["response"] == response}
        assert max(mu_star, key=mu_star.get) == "pop_size", (response, mu_star)
        others = [v for name, v in mu_star.items() if name != "pop_size"]
        assert max(others) < 0.25 * mu_star["pop_size"], (response, mu_star)
    design = {int(r["point"]): r for r in read_csv(out / "design.csv")}
    # main effects: the mean HV of the points at each swarm size, larger swarms better
    hv = {}
    for row in read_csv(out / "responses.csv"):
        hv.setdefault(int(design[int(row["point"])]["pop_size"]), []).append(float(row["hv"]))
    effects = {
        float(r["value"]): float(r["mean"])
        for r in read_csv(out / "main_effects.csv")
        if r["parameter"] == "pop_size" and r["response"] == "hv"
    }
    assert effects == pytest.approx({float(k): np.mean(v) for k, v in hv.items()})
    assert effects[1024.0] > effects[16.0]
    # every run got the design's values: its swarm (pBest = initial swarm) is its pop_size
    for folder in (out / "runs").glob("zdt1/omopso/point_*/replicate_*"):
        config = json.loads((folder / "config.json").read_text())
        point = config["sensitivity"]["point"]
        assert config["pop_size"] == int(design[point]["pop_size"])
        assert config["sensitivity"]["parameters"]["pop_size"] == config["pop_size"]
        assert config["algorithm_options"]["inertia"] == pytest.approx(
            [float(design[point]["inertia.start"]), 0.1]
        )


def test_outputs_of_a_finished_analysis(small_reference):
    rows = read_csv(small_reference / "sensitivity.csv")
    assert {(r["algorithm"], r["response"]) for r in rows} == {
        (a, r) for a in ("omopso", "omopso-plus") for r in ("hv", "igd_plus")
    }
    assert set(rows[0]) == {
        "algorithm", "problem", "response", "parameter", "mu_star", "mu_star_conf", "sigma", "mu",
        "noise_floor",
    }  # fmt: skip
    for row in rows:  # every index is a plain number; no noise floor from one replicate
        assert all(np.isfinite(float(row[c])) for c in ("mu_star", "mu_star_conf", "sigma", "mu"))
        assert np.isnan(float(row["noise_floor"]))
    responses = read_csv(small_reference / "responses.csv")
    assert len(responses) == 16
    hv = np.array([float(r["hv"]) for r in responses])
    assert ((hv > 0) & (hv <= 1)).all()
    summary = json.loads((small_reference / "summary.json").read_text())
    assert summary["normalisation"]["zdt1"]["returns"] == "training"
    defaults = {p["name"]: p["defaults"] for p in summary["parameters"]}
    assert defaults["inertia.end"] == {"omopso": 0.1, "omopso-plus": 0.1}
    assert defaults["c2"] == {"omopso": 1.5, "omopso-plus": [1.5, 2.5]}
    for kind in ("mu_sigma", "bars"):
        for suffix in ("png", "svg"):
            assert (small_reference / f"{summary['figures'][kind]['zdt1']}.{suffix}").is_file()
    page = (small_reference / "index.html").read_text()
    assert "mu_sigma_zdt1.png" in page and "OMOPSO-RL+" in page


def _analysis_files(folder: Path) -> dict[str, bytes]:
    """Every file of an analysis folder but its runs, by relative path."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.relative_to(folder).parts[0] != "runs"
    }


def test_a_finished_analysis_runs_nothing_and_gives_the_same_indices(small_reference):
    before = _analysis_files(small_reference)
    assert {"sensitivity.csv", "index.html", "figures/bars_zdt1.svg"} <= set(before)
    executor = SerialExecutor()
    sensitivity = load(write(small_reference.parent, SMALL))
    result = run_sensitivity(sensitivity, small_reference, executor=executor, quiet=True)
    assert executor.calls == 0 and result.already_done == result.total
    # rewritten identically, figures included (SVGs carry no date and no random ids)
    after = _analysis_files(small_reference)
    assert sorted(after) == sorted(before)
    assert [name for name in before if after[name] != before[name]] == []


def test_sobol_indices_are_salibs_on_the_responses_of_the_design(tmp_path):
    from SALib.analyze import sobol

    text = (
        textwrap.dedent(ONE_THAT_MATTERS)
        .replace("trajectories = 5\nlevels = 2", 'method = "sobol"\nsamples = 4')
        .replace("replicates = 4", "replicates = 1")
    )
    out = tmp_path / "out"
    sensitivity = load(write(tmp_path, text))
    assert run_sensitivity(sensitivity, out, executor=SerialExecutor(), quiet=True).ok
    assert len(read_csv(out / "design.csv")) == 4 * (3 + 2)
    # responses.csv, averaged over replicates in design order, analysed by SALib directly
    Y = np.zeros(len(sensitivity.design))
    for row in read_csv(out / "responses.csv"):
        Y[int(row["point"])] += float(row["hv"])
    expected = sobol.analyze(sensitivity.salib_problem, Y, calc_second_order=False)
    rows = [r for r in read_csv(out / "sensitivity.csv") if r["response"] == "hv"]
    assert [r["parameter"] for r in rows] == sensitivity.names
    np.testing.assert_allclose([float(r["S1"]) for r in rows], expected["S1"], rtol=1e-12)
    np.testing.assert_allclose([float(r["ST"]) for r in rows], expected["ST"], rtol=1e-12)
    assert all(np.isfinite(float(r["ST_conf"])) for r in rows)


def test_two_local_workers_give_the_reference_results(small_reference, tmp_path):
    source = write(tmp_path, SMALL)
    result = run_sensitivity(load(source), tmp_path / "out", executor=LocalExecutor(2), quiet=True)
    assert result.ok
    for name in ("sensitivity.csv", "responses.csv", "design.csv"):
        assert (tmp_path / "out" / name).read_text() == (small_reference / name).read_text()


def test_ray_gives_the_reference_results(small_reference, tmp_path):
    pytest.importorskip("ray")
    source = write(tmp_path, SMALL)
    sensitivity = load(source, {"executor": "ray", "workers": 2})
    assert run_sensitivity(sensitivity, tmp_path / "out", quiet=True).ok
    for name in ("sensitivity.csv", "responses.csv"):
        assert (tmp_path / "out" / name).read_text() == (small_reference / name).read_text()


def _runs(out: Path) -> list[Path]:
    return list((out / "runs").glob("*/*/point_*/replicate_*")) if (out / "runs").is_dir() else []


def test_killed_analysis_resumes_to_the_same_indices(small_reference, tmp_path):
    source = write(tmp_path, SMALL)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "omopso_rl.cli", "sensitivity", str(source), "--out", str(out)]
    process = subprocess.Popen(
        [*command, "--workers", "1", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while len(_runs(out)) < 2:
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(process.pid, signal.SIGKILL)  # the driver and its worker, while jobs are left
    process.wait(timeout=30)
    done = len(_runs(out))
    assert done < 16 and not (out / "sensitivity.csv").exists()
    executor = SerialExecutor()
    assert run_sensitivity(load(source), out, executor=executor, quiet=True).ok
    assert executor.calls == 16 - done
    for name in ("sensitivity.csv", "responses.csv", "design.csv"):
        assert (out / name).read_text() == (small_reference / name).read_text()


def test_noise_floor_is_the_mu_star_of_a_parameter_without_effect():
    from SALib.analyze import morris as morris_analyze
    from SALib.sample import morris as morris_sample

    from omopso_rl.sensitivity.analysis import noise_floor

    # by hand: sigma^2 = 2 at both points, R = 2, levels 4 (step 2/3): 2 sqrt(2) / (2/3 sqrt(2 pi))
    assert noise_floor(np.array([[0.0, 2.0], [1.0, 3.0]]), 4) == pytest.approx(3 / np.sqrt(np.pi))
    assert np.isnan(noise_floor(np.array([[0.0], [1.0]]), 4))
    # and against SALib on pure noise: no parameter has any effect, mu* is the noise floor
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1], [0, 1]]}
    design = morris_sample.sample(problem, 400, num_levels=4, seed=1)
    values = np.random.default_rng(2).normal(0.0, 0.3, size=(len(design), 3))
    result = morris_analyze.analyze(problem, design, values.mean(axis=1), num_levels=4, seed=3)
    np.testing.assert_allclose(result["mu_star"], noise_floor(values, 4), rtol=0.08)


def test_a_change_of_an_algorithms_defaults_makes_another_analysis(small_reference, monkeypatch):
    from omopso_rl.algorithms.omopso import algorithm as omopso

    changed = {**omopso.VARIANT_DEFAULTS["plus"], "distribution_index": 30.0}
    monkeypatch.setitem(omopso.VARIANT_DEFAULTS, "plus", changed)
    sensitivity = load(write(small_reference.parent, SMALL))
    assert sensitivity.algorithm_defaults["omopso-plus"]["distribution_index"] == 30.0
    with pytest.raises(UserError, match="other settings.*algorithm_defaults"):
        run_sensitivity(sensitivity, small_reference, executor=SerialExecutor(), quiet=True)


def test_a_study_and_its_report_take_test_problems(tmp_path, capsys):
    source = write(
        tmp_path,
        """
        [study]
        seed = 1
        environments = ["zdt1", "dtlz2"]
        algorithms = ["omopso", "nsga2"]
        trials = 1
        [run]
        pop_size = 8
        generations = 4
        """,
        "study.toml",
    )
    out, report = tmp_path / "study", tmp_path / "report"
    assert main(["study", str(source), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    assert main(["held-out", str(out), "--quiet"]) == 0  # nothing to hold out: left alone
    assert not list(out.rglob("held_out.csv"))
    assert main(["report", str(out), "--out", str(report), "--returns", "training"]) == 0
    summary = json.loads((report / "summary.json").read_text())
    assert set(summary["environments"]) == {"zdt1", "dtlz2"}
    # the report reads ZDT1's minimised objectives negated: its reference front is -f
    front = np.loadtxt(report / "reference_fronts" / "zdt1.csv", delimiter=",", skiprows=1)
    assert (front <= 0).all()


def test_mu_sigma_labels_do_not_overlap_and_titles_name_sensitivity():
    from omopso_rl.sensitivity.figures import figure_title, label_places

    # five points in one spot and three in a row: no two 7-point labels may share a box
    points = [(1.0, 1.0)] * 5 + [(1.02, 1.0), (1.04, 1.0), (3.0, 2.0)]
    texts = ["inertia.start", "c1", "c2", "pop_size", "epsilon_fraction", "a", "bb", "far"]
    places = label_places(points, texts, (0.0, 4.0, 0.0, 3.0), (400.0, 300.0))
    boxes = []
    for (x, y), text, (dx, dy, align) in zip(points, texts, places, strict=True):
        left = x * 100 + dx - (4.0 * len(text) if align == "right" else 0)
        boxes.append((left, y * 100 + dy, left + 4.0 * len(text), y * 100 + dy + 8))
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (a, b)
    assert places[-1] == (3, 3, "left")  # a lone point keeps the nearest spot
    title = figure_title("zdt1", "hv", "μ*")
    assert "sensitivity of HV" in title and "higher is better" not in title
