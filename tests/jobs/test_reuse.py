"""A study that copies the runs another study folder already holds (``study --reuse``)."""

from __future__ import annotations

import json
import textwrap
from importlib.metadata import version
from pathlib import Path

import pytest
from serial_executor import SerialExecutor

from omopso_rl.cli import main
from omopso_rl.run.folder import load_run
from omopso_rl.study import load_study, run_study

pytestmark = pytest.mark.slow  # runs studies

FIRST = """
[study]
name = "first"
seed = 5
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2", "omopso"]
trials = 1

[run]
pop_size = 4
generations = 2
episodes = 1
max_episode_steps = 30
held_out_episodes = 2
"""
# The first study's jobs and one more algorithm and one more trial: 6 jobs, 2 of them the
# first study's runs.
GROWN = (
    FIRST.replace('name = "first"', 'name = "grown"')
    .replace('["nsga2", "omopso"]', '["nsga2", "omopso", "spea2"]')
    .replace("trials = 1", "trials = 2")
)
COPIED = ("front.csv", "held_out.csv", "history_fronts.csv", "policies.npz", "front.png")


def study(folder: Path, text: str, name: str):
    path = folder / f"{name}.toml"
    path.write_text(textwrap.dedent(text))
    return load_study(path)


def run(folder: Path, text: str, name: str, reuse=()):
    return run_study(
        study(folder, text, name), folder / name, executor=SerialExecutor(), quiet=True, reuse=reuse
    )


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reuse")
    assert run(folder, FIRST, "first").ok
    return folder


def test_the_runs_of_another_study_are_copied_not_run(first, tmp_path):
    result = run(tmp_path, GROWN, "grown", reuse=[first / "first"])
    assert result.ok and len(result.completed) == 6
    copied = sorted((job.algorithm, job.trial) for job in result.reused)
    assert copied == [("nsga2", 0), ("omopso", 0)]
    fresh = run(tmp_path, GROWN, "fresh")  # the same study without --reuse
    assert fresh.ok and not fresh.reused
    for job in result.reused:
        source, mine, theirs = (
            job.folder(first / "first"),
            job.folder(tmp_path / "grown"),
            job.folder(tmp_path / "fresh"),
        )
        for name in COPIED:
            assert (mine / name).read_bytes() == (source / name).read_bytes(), name
        assert (mine / "history.csv").read_bytes() == (source / "history.csv").read_bytes()
        # the copy is the run the study would have made (wall times apart)
        for name in ("front.csv", "held_out.csv", "history_fronts.csv"):
            assert (mine / name).read_bytes() == (theirs / name).read_bytes(), name
        config = json.loads((mine / "config.json").read_text())
        assert config["study"]["name"] == "grown"
        assert (mine / "config.json").read_bytes() == (theirs / "config.json").read_bytes()
        assert load_run(mine).config == config
    budgets = (tmp_path / "grown" / "budgets.csv").read_text()
    assert budgets == (tmp_path / "fresh" / "budgets.csv").read_text()
    again = run(tmp_path, GROWN, "grown", reuse=[first / "first"])  # nothing left to do
    assert again.already_done == 6 and not again.completed


def test_runs_with_other_settings_are_run_again(first, tmp_path):
    other = GROWN.replace("episodes = 1", "episodes = 2")
    result = run(tmp_path, other, "grown", reuse=[first / "first"])
    assert result.ok and len(result.completed) == 6 and not result.reused


def test_a_damaged_run_is_not_copied(first, tmp_path):
    source = tmp_path / "source"
    run(tmp_path, FIRST, "source")
    damaged = next(job for job in study(tmp_path, FIRST, "source").jobs() if job.trial == 0)
    (damaged.folder(source) / "front.csv").write_text("not,a,front\n")
    result = run(tmp_path, FIRST.replace('"first"', '"again"'), "again", reuse=[source])
    assert result.ok and len(result.completed) == 2 and len(result.reused) == 1
    assert damaged not in result.reused


@pytest.mark.parametrize("installed", [True, False])
def test_a_run_that_records_more_packages_is_copied_at_their_installed_versions(
    first, tmp_path, installed
):
    # PGMORL's runs record torch and morl-baselines beside the study's packages; a run is
    # copied when each package it records is at the installed version (scipy stands in here)
    source = tmp_path / "source"
    run(tmp_path, FIRST, "source")
    job = next(job for job in study(tmp_path, FIRST, "source").jobs() if job.algorithm == "nsga2")
    path = job.folder(source) / "config.json"
    config = json.loads(path.read_text())
    config["versions"]["scipy"] = version("scipy") if installed else "0.0.1"
    path.write_text(json.dumps(config, indent=2))
    result = run(tmp_path, FIRST.replace('"first"', '"again"'), "again", reuse=[source])
    assert result.ok and len(result.completed) == 2
    assert (job in result.reused) is installed and len(result.reused) == 1 + installed


def test_a_folder_that_is_no_study_is_one_line(tmp_path, capsys):
    path = tmp_path / "first.toml"
    path.write_text(textwrap.dedent(FIRST))
    code = main(["study", str(path), "--out", str(tmp_path / "out"), "--reuse", str(tmp_path)])
    assert code != 0
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "not a study folder" in error
    assert not (tmp_path / "out").exists()
