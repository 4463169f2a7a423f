"""``omopso-rl compare``: two tiny paired studies of one budget that differ in their policy
set-up (the paper's 4-4-4 network on raw observations, and a linear policy on normalised
ones), set side by side on one HV normalisation."""

from __future__ import annotations

import csv
import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line

from omopso_rl.analysis.indicators import (
    absolute_hypervolume,
    bounded_hypervolume,
    hv_bounds,
    non_dominated_points,
)
from omopso_rl.analysis.reference_points import declared_point
from omopso_rl.cli import main
from omopso_rl.run.folder import load_run

STUDY = """
[study]
name = "{name}"
seed = 5
paired = true
environments = ["mo-swimmer-v5"]
algorithms = ["omopso", "nsga2"]
trials = 2

[run]
pop_size = 6
generations = {generations}
episodes = 1
max_episode_steps = 60
held_out_episodes = 2
{setup}
"""


def make_study(root: Path, name: str, setup: str = "", generations: int = 2) -> Path:
    source = root / f"{name}.toml"
    text = STUDY.format(name=name, generations=generations, setup=setup)
    source.write_text(textwrap.dedent(text))
    out = root / name
    assert main(["study", str(source), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    return out


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    paper = make_study(root, "setup-tiny-paper")
    linear = make_study(
        root, "setup-tiny-linear-norm", 'hidden = []\nobservation_filter = "mean-std"'
    )
    return root, paper, linear


def runs_of(study: Path) -> list:
    return [load_run(p) for p in sorted((study / "runs").glob("*/*/trial_*"))]


@pytest.mark.slow
def test_one_normalisation_over_every_set_up(studies):
    root, paper, linear = studies
    out = root / "comparison"
    assert main(["compare", str(paper), str(linear), "--out", str(out)]) == 0
    data = json.loads((out / "comparison.json").read_text())
    assert [s["label"] for s in data["setups"]] == ["paper", "linear-norm"]
    assert data["setups"][1]["settings"]["hidden"] == []
    records = {"paper": runs_of(paper), "linear-norm": runs_of(linear)}
    finals = {
        (label, r.algorithm, str(r.trial)): non_dominated_points(r.held_out)
        for label, rs in records.items()
        for r in rs
    }
    bounds = hv_bounds(finals.values())  # the bounds of all eight final sets together
    point, _ = declared_point("mo-swimmer-v5", "pgmorl", 2)
    rows = (out / "comparison.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header == ["env", "setup", "algorithm", "trial", "hv", "hv_abs", "eum",
                      "cardinality", "episode_length"]  # fmt: skip
    assert len(rows) == 1 + 8
    for line in rows[1:]:
        row = dict(zip(header, line.split(","), strict=True))
        final = finals[(row["setup"], row["algorithm"], row["trial"])]
        assert float(row["hv"]) == bounded_hypervolume(final, bounds)
        assert float(row["hv_abs"]) == absolute_hypervolume(final, point)
        assert float(row["cardinality"]) == len(final)
        assert float(row["episode_length"]) == 60.0  # swimmer never ends before its cap
    hvs = [float(line.split(",")[4]) for line in rows[1:]]
    assert max(hvs) > min(hvs) >= 0.0
    tests = [t for t in data["tests"] if t["indicator"] == "hv"]
    assert len(tests) == 1 and tests[0]["blocks"] == 4 and tests[0]["baseline"] == "paper"
    text = (out / "comparison.md").read_text()
    assert "linear, mean-std observations" in text and "| OMOPSO-RL |" in text


@pytest.mark.slow
def test_the_absolute_hv_is_the_report_s(studies, tmp_path):
    """The same run has the same absolute HV in the comparison and in its study's report."""
    _, paper, linear = studies
    out = tmp_path / "comparison"
    assert main(["compare", str(paper), str(linear), "--out", str(out), "--labels", "a,b"]) == 0
    report = tmp_path / "report"
    assert main(["report", str(paper), "--out", str(report)]) == 0
    with open(report / "final_indicators.csv") as handle:
        expected = {
            (r[1], r[2]): float(r[4])
            for r in (line.split(",") for line in handle.read().splitlines()[1:])
            if r[3] == "hv_abs"
        }
    lines = (out / "comparison.csv").read_text().splitlines()[1:]
    got = {(r[2], r[3]): float(r[5]) for r in (x.split(",") for x in lines) if r[1] == "a"}
    assert got == pytest.approx(expected, rel=1e-12) and len(got) == 4


@pytest.mark.slow
def test_a_study_of_another_budget_is_one_line(studies, capsys):
    root, paper, _ = studies
    longer = make_study(root, "setup-tiny-longer", generations=3)
    code, _, err = cli(capsys, "compare", str(paper), str(longer), "--out", str(root / "x"))
    assert code == 2 and one_line(err, "another budget", "generations")
    assert not (root / "x").exists()


@pytest.mark.slow
def test_bad_arguments_are_one_line(studies, capsys, tmp_path):
    _, paper, linear = studies
    code, _, err = cli(capsys, "compare", str(paper), "--out", str(tmp_path / "x"))
    assert code == 2 and one_line(err, "at least two")
    code, _, err = cli(
        capsys, "compare", str(paper), str(linear), "--out", str(tmp_path / "y"), "--labels", "a"
    )
    assert code == 2 and one_line(err, "--labels")
    code, _, err = cli(capsys, "compare", str(paper), str(tmp_path / "nowhere"), "--out", "z")
    assert code == 2 and one_line(err, "no such directory")
    out = tmp_path / "done"
    assert main(["compare", str(paper), str(linear), "--out", str(out)]) == 0
    code, _, err = cli(capsys, "compare", str(paper), str(linear), "--out", str(out))
    assert code == 2 and one_line(err, "--force")
    assert main(["compare", str(paper), str(linear), "--out", str(out), "--force"]) == 0
    code, _, err = cli(capsys, "compare", str(paper), str(linear), "--out", str(paper))
    assert code == 2 and one_line(err)
    assert np.all([p.is_dir() for p in (paper / "runs").iterdir()])


@pytest.mark.slow
def test_the_api_gives_the_command_s_numbers(studies, tmp_path):
    import omopso_rl

    _, paper, linear = studies
    numbers = omopso_rl.compare_setups([paper, linear], out=tmp_path / "api")
    assert main(["compare", str(paper), str(linear), "--out", str(tmp_path / "cli")]) == 0
    for name in ("comparison.csv", "comparison.md", "comparison.json"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    assert len(numbers["rows"]) == 8 and numbers["protocol"] == "paper"


@pytest.mark.slow
def test_the_morl_baselines_protocol_takes_the_discounted_returns(studies, tmp_path):
    _, paper, linear = studies
    out = tmp_path / "mb"
    assert (
        main(
            ["compare", str(paper), str(linear), "--out", str(out)]
            + ["--protocol", "morl-baselines"]
        )
        == 0
    )
    data = json.loads((out / "comparison.json").read_text())
    assert data["protocol"] == "morl-baselines"
    assert data["reference_points"]["mo-swimmer-v5"]["point"] == [-100.0, -100.0]
    discounted = {
        (r.algorithm, str(r.trial)): non_dominated_points(r.held_out_discounted)
        for r in runs_of(paper)
    }
    lines = (out / "comparison.csv").read_text().splitlines()[1:]
    rows = [x.split(",") for x in lines if x.split(",")[1] == "paper"]
    assert len(rows) == 4
    for row in rows:
        final = discounted[(row[2], row[3])]
        assert float(row[5]) == absolute_hypervolume(final, np.array([-100.0, -100.0]))
        assert float(row[7]) == len(final)


@pytest.mark.slow
def test_the_morl_baselines_protocol_without_discounted_returns_is_one_line(
    studies, tmp_path, capsys
):
    _, paper, linear = studies
    older = tmp_path / "older"
    shutil.copytree(linear, older)
    for config in older.glob("runs/*/*/trial_*/config.json"):
        (config.parent / "held_out_discounted.csv").unlink()
        data = json.loads(config.read_text())
        data["held_out"].pop("discount")
        config.write_text(json.dumps(data))
    code, _, err = cli(
        capsys, "compare", paper, older, "--out", tmp_path / "x", "--protocol", "morl-baselines"
    )
    assert code == 2
    one_line(err, "no held-out returns discounted with gamma 0.99", "omopso-rl held-out")
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_an_ablation_of_one_algorithm_s_options_is_named_and_paired(studies, tmp_path):
    """A study that differs from the baseline only in ``[algorithm_options.omopso]``: its set-up
    names the options, the set-ups without options say nothing of them, and the tests pair
    the (algorithm, trial) blocks, NSGA-II's runs the same in both (its options did not change)."""
    root, paper, _ = studies
    ablation = make_study(
        root, "setup-tiny-mutation", "\n[algorithm_options.omopso]\nmutated_share = 0.5"
    )
    out = tmp_path / "ablation"
    assert main(["compare", str(paper), str(ablation), "--out", str(out)]) == 0
    comparison = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    settings = {s["label"]: s["settings"] for s in comparison["setups"]}
    assert "algorithm_options" not in settings["paper"]
    assert settings["mutation"]["algorithm_options"] == {"omopso": {"mutated_share": 0.5}}
    text = (out / "comparison.md").read_text(encoding="utf-8")
    assert "- **mutation**: 4-4-4, OMOPSO-RL with mutated_share = 0.5 (" in text
    assert {t["blocks"] for t in comparison["tests"]} == {4}  # 2 algorithms x 2 trials
    with open(out / "comparison.csv", encoding="utf-8") as handle:
        hv = {(r["setup"], r["algorithm"], r["trial"]): r["hv"] for r in csv.DictReader(handle)}
    assert len(hv) == 8
    for trial in ("0", "1"):
        assert hv[("paper", "nsga2", trial)] == hv[("mutation", "nsga2", trial)]
