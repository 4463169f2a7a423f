"""Each algorithm's worst run per environment, and the design a report says it shows: the
table picks the minimum, and a paired and an unpaired synthetic study's reports."""

import csv
import json

import numpy as np
import pytest

from omopso_rl.analysis.summary import Observation
from omopso_rl.cli import main
from omopso_rl.core.policies import PolicySpec
from omopso_rl.report.worst_runs import worst_runs, worst_runs_markdown
from omopso_rl.run.folder import HISTORY_COLUMNS, RunRecord, write_run

SPEC = PolicySpec(obs_dim=2, action_type="discrete", action_dim=2, hidden=(2,))
ENVIRONMENTS = ("mo-swimmer-v5", "mo-hopper-v5")
# held-out radius per algorithm and trial: omopso collapses in trial 2 of every environment
RADIUS = {"omopso": (1.5, 1.6, 0.2, 1.55), "nsga2": (1.2, 1.25, 1.1, 1.3)}
TRIALS = 4


def test_the_worst_run_is_the_minimum_hv_with_the_eum_of_that_run():
    hv = {"0": 0.8, "1": 0.03, "2": 0.5, "3": 0.03, "10": 0.9}
    observations = [Observation("env", "omopso", t, "hv", v) for t, v in hv.items()]
    observations += [Observation("env", "omopso", "4", "hv", float("nan"))]  # left out
    observations += [Observation("env", "nsga2", "0", "hv", 0.3)]
    observations += [Observation("env", "omopso", "1", "igd_plus", 0.0)]  # not HV
    utility = [("env", "omopso", t, "eum", 100.0 + int(t)) for t in hv]
    utility += [("env", "omopso", "1", "cardinality", 1.0)]
    rows = worst_runs(observations, utility, ["omopso", "nsga2"])
    assert [(r["algorithm"], r["trial"]) for r in rows] == [("omopso", "1"), ("nsga2", "0")]
    first = rows[0]
    assert first["hv"] == 0.03 and first["eum"] == 101.0  # trial 1 before the tied trial 3
    assert first["median_hv"] == pytest.approx(0.5) and first["n_trials"] == 5
    assert rows[1]["eum"] is None  # no EUM row for it
    text = worst_runs_markdown(rows)
    assert "| env | OMOPSO-RL | 1 | 0.0300 | 101.00 | 0.5000 | 5 |" in text


def _write_run(root, env, algorithm, trial, paired):
    m = 2 if env == "mo-swimmer-v5" else 3
    base = np.abs(np.random.default_rng(m).normal(size=(4, m)))
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    fronts = {g: base * (1.0 + 0.5 * g) for g in range(3)}
    history = {c: np.arange(3) for c in HISTORY_COLUMNS}
    history["evaluations"] = 10 * (np.arange(3) + 1)
    history["steps"] = 1000 * (np.arange(3) + 1)
    config = {
        "env_id": env,
        "algorithm": algorithm,
        "seed": 100 * trial + len(algorithm),
        "trial": trial,
        "episodes": 5,
        "held_out": {"episodes": 7, "seed": 1, "candidate": 0},
    }
    if paired:
        config["paired"] = {"trial_seed": 1000 + trial + m}
    record = RunRecord(
        config=config,
        objective_names=[f"r{i}" for i in range(m)],
        front=fronts[2],
        weights=np.zeros((4, SPEC.n_weights)),
        policy=SPEC,
        history=history,
        history_fronts=fronts,
        held_out=base * RADIUS[algorithm][trial],
    )
    folder = root / "runs" / env / algorithm / f"trial_{trial:02d}"
    write_run(folder, record, figure=lambda record, folder: (folder / "front.png").write_bytes(b""))


@pytest.fixture(scope="module", params=[True, False], ids=["paired", "unpaired"])
def report(request, tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    for env in ENVIRONMENTS:
        for algorithm in RADIUS:
            for trial in range(TRIALS):
                _write_run(root, env, algorithm, trial, request.param)
    out = root / "report"
    assert main(["report", str(root), "--out", str(out)]) == 0
    return request.param, out


@pytest.mark.slow  # builds two synthetic studies and reports them
def test_the_report_writes_each_algorithms_worst_run(report):
    _, out = report
    with open(out / "worst_runs.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    summary = json.loads((out / "summary.json").read_text())
    assert [(r["env"], r["algorithm"], r["trial"]) for r in rows] == [
        (env, algorithm, "2") for env in summary["environments"] for algorithm in RADIUS
    ]
    finals = {}
    with open(out / "final_indicators.csv", newline="") as handle:
        for r in csv.DictReader(handle):
            finals[(r["env"], r["algorithm"], r["trial"], r["indicator"])] = float(r["value"])
    for row in rows:
        key = (row["env"], row["algorithm"])
        hv = [finals[(*key, str(t), "hv")] for t in range(TRIALS)]
        assert float(row["hv"]) == min(hv)
        assert float(row["eum"]) == finals[(*key, row["trial"], "eum")]
        assert row["returns"] == "held-out"
    assert len(summary["worst_runs"]) == len(rows)
    page = (out / "index.html").read_text()
    assert "<h2>Worst runs</h2>" in page and "href='worst_runs.csv'" in page
    assert (out / "worst_runs.md").read_text().startswith("Each algorithm's worst run")


@pytest.mark.slow
def test_the_report_says_which_design_its_ranks_use(report):
    paired, out = report
    summary = json.loads((out / "summary.json").read_text())
    page = (out / "index.html").read_text()
    ranks = (out / "ranks.md").read_text()
    if paired:
        assert summary["paired"] is True
        assert summary["hv"]["n_blocks"] == len(ENVIRONMENTS) * TRIALS
        assert summary["hv"]["average_ranks"]["omopso"] == pytest.approx(1.25)  # 2nd in trial 2
        assert summary["overall"]["descriptive"] is True
        assert "Paired design" in page and "Paired design" in ranks
        assert "Overall (descriptive)" in ranks
        assert "signed-rank test over every (environment, trial) pair" in page
        assert (out / "ranks_utility.md").read_text().startswith("Paired design")
    else:
        assert "paired" not in summary and summary["hv"]["n_blocks"] == len(ENVIRONMENTS)
        assert "Unpaired design (the paper&#x27;s)" in page
        assert ranks.startswith("| Average rank |")
        assert "descriptive" not in ranks
