"""The run folder and the uninterrupted tiny study that the safety tests compare against."""

from __future__ import annotations

import pytest
from safety_setup import write_study
from serial_executor import SerialExecutor

from omopso_rl.run.folder import write_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.study import load_study, run_study


@pytest.fixture(scope="session")
def run_folder(tmp_path_factory):
    """A real run folder (mo-swimmer-v5, a handful of evaluations)."""
    spec = RunSpec("mo-swimmer-v5", "nsga2", pop_size=4, generations=1, episodes=1)
    spec = RunSpec(**{**spec.__dict__, "max_episode_steps": 20})
    path = tmp_path_factory.mktemp("run") / "run"
    write_run(path, run_spec(spec))
    return path


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """The tiny study, run serially without interruption."""
    folder = tmp_path_factory.mktemp("reference")
    source = write_study(folder)
    assert run_study(load_study(source), folder / "out", executor=SerialExecutor(), quiet=True).ok
    return folder / "out"
