"""Every script of examples/ and the README's quickstart, run at their tiny budgets, with their
results checked."""

from __future__ import annotations

import os
import re
import runpy
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from omopso_rl.cli import main as cli

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def example(name: str):
    """The ``main`` of ``examples/<name>.py`` (run as a module, not as ``__main__``)."""
    return runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="example")["main"]


def test_every_example_has_a_test():
    tested = {"train_and_act", "discrete_policy", "study_and_report", "constrained_problem"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_train_and_act(tmp_path):
    got = example("train_and_act")(tmp_path)
    assert [row["generation"] for row in got["rows"]] == [0, 1, 2, 3]
    np.testing.assert_array_equal(got["replayed"], got["run"].held_out)
    assert got["action"].shape == (2,)
    history = tmp_path / "swimmer" / "history.csv"
    assert (tmp_path / "swimmer-history.csv").read_bytes() == history.read_bytes()


def test_discrete_policy(tmp_path):
    got = example("discrete_policy")(tmp_path)
    np.testing.assert_array_equal(got["replayed"], got["run"][0].held_out_returns)
    assert got["greedy"].shape == (3,)


def test_constrained_problem():
    got = example("constrained_problem")()
    assert got["feasible"] and got["igd_plus"] < 0.05


@pytest.mark.slow  # a study of four runs and its report
def test_study_and_report(tmp_path):
    got = example("study_and_report")(tmp_path)
    assert len(got["result"].completed) == 2 and not got["result"].failures
    assert (tmp_path / "tiny-report" / "index.html").is_file()
    assert set(got["hv"]) == {"omopso", "nsga2"} and all(v > 0 for v in got["hv"].values())


def blocks(language: str) -> list[str]:
    """The README's ``language`` code blocks of its Quickstart section."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    return re.findall(rf"```{language}\n(.*?)```", section, flags=re.S)


@pytest.mark.slow  # a tiny study and its report
def test_the_readme_quickstart(tmp_path, monkeypatch, capsys):
    shell, python = blocks("sh"), blocks("python")
    assert len(shell) == 1 and len(python) == 1
    lines = [line.split("#")[0].split() for line in shell[0].strip().splitlines()]
    assert len(lines) + len(python[0].strip().splitlines()) <= 10
    shutil.copytree(ROOT / "studies", tmp_path / "studies")
    monkeypatch.chdir(tmp_path)
    for line in shell[0].strip().splitlines():
        words = shlex.split(line.split("#")[0])
        assert words[0] == "omopso-rl"
        assert cli(words[1:]) == 0, line
    namespace: dict = {}
    exec(compile(python[0], "README.md", "exec"), namespace)
    run, env = namespace["run"], namespace["env"]
    assert namespace["action"].shape == (2,)
    replayed = np.mean([run[0].rollout(env, e) for e in run.held_out_episodes()], axis=0)
    np.testing.assert_array_equal(replayed, run[0].held_out_returns)
    assert (tmp_path / "results" / "tiny-report" / "index.html").is_file()
    assert os.path.isdir(tmp_path / "results" / "tiny" / "runs")
