"""Bad inputs and faults: each case of the fault probe, reproduced and checked.

Cases: (4) a MUJOCO_GL that MuJoCo refuses, (5) environments whose optional packages are
missing, (6) unbounded action spaces and a job whose run folder cannot be written, (7) a Ray
address where nothing listens, (9) sensitivity designs too large to draw, (11) empty items of
comma lists; and SIGTERM of ``run``, runs of test problems given to ``evaluate`` and ``render``,
``held-out`` re-evaluating a study over other episodes, and weight bounds that overflow.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor

from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.jobs import service as jobs
from omopso_rl.jobs.executors import JobFailure, RayExecutor, check_reachable
from omopso_rl.run.folder import load_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.sensitivity import load
from omopso_rl.study import STUDY_FILE, load_study, run_study

TINY = ["--pop-size", "4", "--generations", "2", "--episodes", "1", "--max-episode-steps", "20"]
TINY_STUDY = """
[study]
name = "faults"
seed = 5
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2"]
trials = 2

[run]
pop_size = 4
generations = 1
episodes = 1
max_episode_steps = 20
held_out_episodes = 2
"""
SENSITIVITY = """
[sensitivity]
name = "faults"
seed = 3
algorithms = ["omopso"]
environments = ["zdt1"]
trajectories = 2

[run]
evaluations = 40

[parameters]
pop_size = [4, 8]
c1 = [1.0, 2.0]
inertia.end = [0.0, 0.2]
"""


def command(*args, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``omopso-rl ARGS`` in a fresh interpreter (the environment decides what it imports)."""
    return subprocess.run(
        [sys.executable, "-m", "omopso_rl", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


def write(folder: Path, text: str, name: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def swimmer_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(["run", "--env", "mo-swimmer-v5", *TINY, "--quiet", "--out", str(out)]) == 0
    return out


# --------------------------------------------------------------------------------------------
# (4) MUJOCO_GL matters only where drawing starts


@pytest.mark.slow
def test_a_mujoco_gl_that_mujoco_refuses_stops_only_render(swimmer_run, tmp_path):
    env = dict(os.environ, MUJOCO_GL="bogus")
    result = command("--help", env=env)
    assert result.returncode == 0 and "COMMAND" in result.stdout, result.stderr
    result = command("evaluate", swimmer_run, "--episodes", "1", "--workers", "1", env=env)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    result = command("render", swimmer_run, "--out", tmp_path / "v", "--quiet", env=env)
    assert result.returncode == 2
    one_line(result.stderr, "MUJOCO_GL=bogus", "egl")
    assert not (tmp_path / "v").exists()


# --------------------------------------------------------------------------------------------
# (5) environments whose optional packages are missing

OPTIONAL = [
    ("mo-lunar-lander-v3", "Box2D", "box2d"),
    ("mo-lunar-lander-continuous-v3", "Box2D", "box2d"),
    ("mo-supermario-v0", "gym_super_mario_bros", "mario"),
    ("mo-highway-v0", "highway_env", "highway"),
]


@pytest.mark.parametrize(("env_id", "module", "extra"), OPTIONAL, ids=[o[0] for o in OPTIONAL])
def test_a_missing_optional_package_is_one_line_before_any_work(
    tmp_path, capsys, env_id, module, extra
):
    if importlib.util.find_spec(module) is not None:
        pytest.skip(f"{module} is installed here: {env_id} can be made")
    install = f"pip install 'mo-gymnasium[{extra}]'"
    code, _, err = cli(capsys, "run", "--env", env_id, *TINY, "--quiet", "--out", tmp_path / "r")
    assert code == 2
    one_line(err, env_id, module, install)
    assert not (tmp_path / "r").exists()
    study = write(tmp_path, TINY_STUDY.replace("mo-swimmer-v5", env_id), "s.toml")
    code, _, err = cli(capsys, "study", study, "--out", tmp_path / "s", "--quiet")
    assert code == 2
    one_line(err, str(study), module, install)
    assert not (tmp_path / "s").exists()
    code, out, _ = cli(capsys, "envs")
    assert code == 0
    assert f"{env_id} (not installed: {install})" in out.splitlines()


# --------------------------------------------------------------------------------------------
# (6) unbounded actions, and no job's exception takes down the driver


def test_unbounded_action_bounds_are_stored_and_read_back(tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = cli(capsys, "run", "--env", "water-reservoir-v0", *TINY, "--out", out, "--quiet")
    assert code == 0, err
    policy = json.loads((out / "config.json").read_text())["policy"]  # strict JSON
    assert policy["action_low"] == [0.0] and policy["action_high"] == ["inf"]
    record = load_run(out)
    assert record.policy.action_high == (np.inf,) and record.policy.action_low == (0.0,)
    code, _, err = cli(capsys, "evaluate", out, "--episodes", "1")
    assert code == 0, err


@pytest.mark.slow
def test_a_study_of_an_unbounded_environment_finishes(tmp_path, capsys):
    study = write(tmp_path, TINY_STUDY.replace("mo-swimmer-v5", "water-reservoir-v0"), "w.toml")
    code, out, err = cli(capsys, "study", study, "--out", tmp_path / "s", "--quiet")
    assert code == 0 and "Traceback" not in err, err
    assert "2 of 2 runs done" in out


def _unwritable_second_trial(item):
    """A job whose run is real but whose record holds a value strict JSON cannot hold: the
    driver's write of it fails, as config.json did for infinite bounds."""
    record = jobs.execute(item)
    if item[0].trial == 1:
        record.config["broken"] = float("nan")
    return record


def _raising_first_trial(item):
    if item[0].trial == 0:
        raise RuntimeError("a job's own bug")
    return jobs.execute(item)


@pytest.mark.parametrize("function", [_unwritable_second_trial, _raising_first_trial])
def test_an_exception_of_one_job_is_its_failure_never_the_drivers(tmp_path, function):
    from omopso_rl.study import open_folder

    study = load_study(write(tmp_path, TINY_STUDY, "t.toml"))
    out = tmp_path / "out"
    with jobs.FolderLock(out):
        study = open_folder(study, out)
        result = jobs.run_jobs(
            study.jobs(),
            study.spec,
            out,
            None,
            marker=STUDY_FILE,
            executor=SerialExecutor(),
            function=function,
            quiet=True,
        )
    assert len(result.completed) == 1 and len(result.failures) == 1
    job, failure = result.failures[0]
    assert isinstance(failure, JobFailure) and "\n" not in failure.error
    assert not (job.folder(out) / "config.json").exists()
    assert (result.completed[0].folder(out) / "config.json").is_file()
    stored = json.loads((out / jobs.FAILURES_FILE).read_text())
    assert [entry["trial"] for entry in stored] == [job.trial]


# --------------------------------------------------------------------------------------------
# (7) a Ray address where nothing listens


def test_an_unreachable_ray_address_is_one_line_within_the_timeout(tmp_path, capsys):
    with pytest.raises(UserError, match="cannot reach the Ray cluster at 127.0.0.1:1"):
        check_reachable("127.0.0.1:1", timeout=3.0)
    with pytest.raises(UserError, match="cannot reach"):
        RayExecutor(1, address="127.0.0.1:1", connect_timeout=3.0)
    with pytest.raises(UserError, match="HOST:PORT"):
        check_reachable("nowhere", timeout=3.0)
    study = write(tmp_path, TINY_STUDY, "t.toml")
    out = tmp_path / "out"
    code, _, err = cli(
        capsys, "study", study, "--out", out, "--executor", "ray", "--address", "127.0.0.1:1"
    )
    assert code == 2
    one_line(err, "127.0.0.1:1", "ray start")
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# (9) sensitivity designs too large to draw


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ("trajectories = 100000000", "sensitivity.trajectories = 100000000"),
        ('method = "sobol"\nsamples = 1099511627776', "sensitivity.samples = 1099511627776"),
        ("trajectories = 2\nreplicates = 1000000", "sensitivity.replicates = 1000000"),
    ],
)
def test_a_design_too_large_is_refused_before_it_is_drawn(tmp_path, capsys, change, key):
    source = write(tmp_path, SENSITIVITY.replace("trajectories = 2", change), "big.toml")
    with pytest.raises(UserError) as caught:
        load(source)
    message = str(caught.value)
    assert "\n" not in message and str(source) in message and key in message
    code, _, err = cli(capsys, "sensitivity", source, "--out", tmp_path / "o", "--quiet")
    assert code == 2
    one_line(err, str(source), key)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_design_points_are_known_before_drawing(tmp_path):
    from omopso_rl.sensitivity.design import design_points

    for change in ("trajectories = 3", 'method = "sobol"\nsamples = 4'):
        sensitivity = load(write(tmp_path, SENSITIVITY.replace("trajectories = 2", change), "s"))
        assert design_points(sensitivity) == len(sensitivity.design)


# --------------------------------------------------------------------------------------------
# (11) empty items of comma lists


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--hidden", "4,,4"],
        ["run", "--hidden", "4,4,"],
        ["run", "--hidden", ",4"],
        ["study", "S", "--envs", "mo-swimmer-v5,,mo-hopper-v5"],
        ["study", "S", "--algorithms", "nsga2,"],
    ],
)
def test_an_empty_item_of_a_comma_list_is_refused(tmp_path, capsys, args):
    study = write(tmp_path, TINY_STUDY, "t.toml")
    args = [str(study) if a == "S" else a for a in args]
    code, _, err = cli(capsys, *args, "--out", tmp_path / "o")
    assert code == 2
    one_line(err, "comma-separated")
    assert not (tmp_path / "o").exists()


def test_an_empty_policy_index_is_refused():
    from omopso_rl.run.render import select_policies

    front = np.zeros((4, 2))
    assert select_policies(front, "0, 3") == [0, 3] and select_policies(front, "1 2") == [1, 2]
    for bad in ("0,,3", "0,", ",1"):
        with pytest.raises(UserError, match="indices such as 0,3,5"):
            select_policies(front, bad)


# --------------------------------------------------------------------------------------------
# The smaller points


@pytest.mark.slow
def test_sigterm_stops_a_run_as_ctrl_c_does(tmp_path):
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "omopso_rl", "run", "--env", "mo-swimmer-v5"]
        + ["--pop-size", "4", "--generations", "100000", "--episodes", "1"]
        + ["--max-episode-steps", "20", "--out", str(out)],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        # stderr is no terminal: one line per generation; the first says the search runs
        first = process.stderr.readline()
        assert first, "the run ended before its first generation"
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "omopso-rl: interrupted"
    assert not out.exists()


def test_runs_of_test_problems_are_refused_by_evaluate_and_render(tmp_path, capsys):
    out = tmp_path / "zdt1"
    code, _, err = cli(
        capsys, "run", "--env", "zdt1", "--pop-size", "4", "--generations", "1", "--out", out
    )
    assert code == 0, err
    code, _, err = cli(capsys, "evaluate", out, "--episodes", "1")
    assert code == 2
    one_line(err, "test problem zdt1", "evaluate")
    code, _, err = cli(capsys, "render", out, "--out", tmp_path / "v", "--quiet")
    assert code == 2
    one_line(err, "test problem zdt1", "render")
    assert not (tmp_path / "v").exists()


@pytest.mark.slow
def test_held_out_over_other_episodes_is_the_studys_identity_after(tmp_path, capsys):
    source = write(tmp_path, TINY_STUDY.replace("trials = 2", "trials = 1"), "t.toml")
    out = tmp_path / "out"
    assert run_study(load_study(source), out, executor=SerialExecutor(), quiet=True).ok
    identity = json.loads((out / STUDY_FILE).read_text())["identity"]
    assert identity["held_out_episodes"] == 2
    code, _, err = cli(capsys, "held-out", out, "--force", "--held-out-episodes", "3", "--quiet")
    assert code == 0, err
    stored = json.loads((out / STUDY_FILE).read_text())
    assert stored["identity"]["held_out_episodes"] == 3
    assert stored["amended"][0]["held_out_episodes"] == [2, 3]
    # the study resumes with it: one more trial is held out over 3 episodes too
    grown = write(tmp_path, TINY_STUDY.replace("held_out_episodes = 2\n", ""), "grown.toml")
    assert run_study(load_study(grown), out, executor=SerialExecutor(), quiet=True).ok
    for trial in (0, 1):
        folder = out / "runs" / "mo-swimmer-v5" / "nsga2" / f"trial_{trial:02d}"
        assert load_run(folder).config["held_out"]["episodes"] == 3
    # and the study file's own value is now another setting
    code, _, err = cli(capsys, "study", source, "--out", out, "--quiet")
    assert code == 2
    one_line(err, "held_out_episodes: 2 here, 3 there")


@pytest.mark.parametrize("bounds", ["-1e308,1e308", "0,1e101"])
def test_weight_bounds_whose_arithmetic_overflows_are_refused(tmp_path, capsys, bounds):
    out = tmp_path / "run"
    code, _, err = cli(capsys, "run", f"--bounds={bounds}", *TINY, "--out", out, "--quiet")
    assert code == 2
    one_line(err, "bounds must lie within")
    assert not out.exists()
    with pytest.raises(UserError, match="bounds must lie within"):
        RunSpec("mo-swimmer-v5", bounds=tuple(float(v) for v in bounds.split(","))).check()
