"""docs/extending.md: an algorithm outside the registry, named by its factory, through a study.

The algorithm file and the study file are taken from the page itself, so that the page's
example is what runs here: a study, its resumption and its report, in fresh processes whose
PYTHONPATH holds the example's package.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from omopso_rl.cli import main

pytestmark = pytest.mark.slow  # runs a study of a researcher's own algorithm

PAGE = Path(__file__).resolve().parents[2] / "docs" / "extending.md"
NAME = "mypackage.mymodule:make"


def _block(language: str, marker: str) -> str:
    blocks = re.findall(rf"```{language}\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)
    return next(b for b in blocks if marker in b)


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    paths = [str(cwd), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    return subprocess.run(
        [sys.executable, "-m", "omopso_rl", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture()
def example(tmp_path: Path) -> Path:
    package = tmp_path / "mypackage"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "mymodule.py").write_text(_block("python", "def make("))
    (tmp_path / "custom.toml").write_text(_block("toml", "[study]"))
    return tmp_path


def test_the_pages_example_runs_resumes_and_reports(example):
    first = _cli(["study", "custom.toml", "--out", "out", "--quiet"], example)
    assert first.returncode == 0, first.stderr
    assert "4 of 4 runs done (4 now)" in first.stdout
    folder = example / "out" / "runs" / "deep-sea-treasure-v0" / "mypackage.mymodule_make"
    config = json.loads((folder / "trial_00" / "config.json").read_text())
    assert config["algorithm"] == NAME
    assert config["algorithm_options"] == {"CR": 0.9}
    stamp = (folder / "trial_00" / "config.json").stat().st_mtime_ns
    shutil.rmtree(folder / "trial_01")  # a study stopped before its last run
    again = _cli(["study", "custom.toml", "--out", "out", "--quiet"], example)
    assert again.returncode == 0, again.stderr
    assert "4 of 4 runs done (1 now)" in again.stdout
    assert (folder / "trial_00" / "config.json").stat().st_mtime_ns == stamp
    assert json.loads((folder / "trial_01" / "config.json").read_text())["algorithm"] == NAME
    done = _cli(["study", "custom.toml", "--out", "out", "--quiet"], example)
    assert done.returncode == 0 and "nothing to do" in done.stdout
    budgets = (example / "out" / "budgets.csv").read_text().splitlines()
    assert sum(NAME in line for line in budgets) == 2
    report = example / "report"
    assert main(["report", str(example / "out"), "--out", str(report)]) == 0
    for table in ("table.md", "table_utility.md"):
        rows = [r for r in (report / table).read_text().splitlines() if NAME in r]
        assert len(rows) == 1 and "OMOPSO-RL" in (report / table).read_text()
    assert NAME in (report / "index.html").read_text()


@pytest.mark.parametrize(
    ("algorithm", "message"),
    [
        # the missing module is named: here the package itself (it imports nothing of its own)
        ("nomodule.anywhere:make", "no module 'nomodule'"),
        ("mypackage.mymodule:missing", "module 'mypackage.mymodule' has no 'missing'"),
        ("mypackage.mymodule:", "package.module:function"),
    ],
)
def test_a_missing_module_or_factory_is_one_line_before_any_job(example, algorithm, message):
    study = (example / "custom.toml").read_text().replace(NAME, algorithm)
    (example / "bad.toml").write_text(study)
    result = _cli(["study", "bad.toml", "--out", "bad", "--quiet"], example)
    assert result.returncode != 0
    assert len(result.stderr.strip().splitlines()) == 1 and message in result.stderr
    assert not (example / "bad").exists()


def test_a_factory_that_returns_no_algorithm_is_refused(example):
    (example / "mypackage" / "other.py").write_text("def make(pop_size, n_obj):\n    return 1\n")
    result = _cli(
        ["run", "--env", "zdt1", "--algorithm", "mypackage.other:make", "--out", "r"], example
    )
    assert result.returncode != 0 and "not a pymoo Algorithm" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    (example / "mypackage" / "broken.py").write_text("raise ValueError('broken')\n")
    result = _cli(
        ["run", "--env", "zdt1", "--algorithm", "mypackage.broken:make", "--out", "b"], example
    )
    assert result.returncode != 0 and "fails to import (ValueError: broken)" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_an_installed_packages_entry_point_names_an_algorithm(example):
    # A distribution's metadata as pip installs it: importlib.metadata finds it on sys.path.
    info = example / "mypackage-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mypackage\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[omopso_rl.algorithms]\ngde3 = {NAME}\n")
    args = ["run", "--env", "zdt1", "--algorithm", "gde3", "--pop-size", "4"]
    result = _cli([*args, "--generations", "2", "--out", "run"], example)
    assert result.returncode == 0, result.stderr
    config = json.loads((example / "run" / "config.json").read_text())
    assert config["algorithm"] == "gde3"
    history = (example / "run" / "history.csv").read_text().splitlines()
    assert len(history) == 4  # header and three generations of four evaluations
    assert history[-1].split(",")[1] == "12"
