"""The real program on tiny budgets, and its answers to bad input."""

import argparse
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from omopso_rl.cli import build_parser
from omopso_rl.run.folder import load_run


def omopso_rl(*args, check=True):
    result = subprocess.run(
        [sys.executable, "-m", "omopso_rl", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check and result.returncode != 0:
        raise AssertionError(f"exit {result.returncode}: {result.stderr[-2000:]}")
    return result


TINY = ["--pop-size", 6, "--generations", 2, "--episodes", 2, "--max-episode-steps", 40, "--quiet"]


@pytest.mark.parametrize(
    "env_id, n_objectives",
    [("mo-swimmer-v5", 2), ("mo-hopper-v5", 3), ("mo-reacher-v5", 4)],
)
@pytest.mark.slow
def test_run_writes_every_file_and_evaluate_reloads_it(tmp_path, env_id, n_objectives):
    out = tmp_path / "run"
    omopso_rl("run", "--env", env_id, "--seed", 3, "--out", out, *TINY)
    record = load_run(out)
    assert record.front.shape[1] == n_objectives and len(record.front) >= 1
    config = json.loads((out / "config.json").read_text())
    assert config["env_id"] == env_id and config["seed"] == 3 and config["pop_size"] == 6
    for package in ("omopso-rl", "mujoco", "gymnasium", "mo-gymnasium", "pymoo"):
        assert config["versions"][package]
    np.testing.assert_array_equal(record.history["generation"], [0, 1, 2])
    np.testing.assert_array_equal(record.history["evaluations"], [6, 12, 18])
    assert (out / "front.png").stat().st_size > 1000
    # re-evaluation on the run's own episode seeds is not promised; the shape and finiteness are
    result = omopso_rl("evaluate", out, "--episodes", 2, "--seed", 5, "--out", tmp_path / "e.csv")
    with open(tmp_path / "e.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0][1:] == record.objective_names
    assert len(rows) == len(record.front) + 1
    assert np.all(np.isfinite(np.array(rows[1:], dtype=float)))
    assert "policy" in result.stdout


@pytest.mark.slow
def test_same_seed_same_front_different_seed_different_front(tmp_path):
    fronts = []
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        omopso_rl("run", "--env", "mo-swimmer-v5", "--seed", seed, "--out", tmp_path / name, *TINY)
        fronts.append((tmp_path / name / "front.csv").read_text())
    assert fronts[0] == fronts[1]
    assert fronts[0] != fronts[2]


@pytest.mark.slow
def test_existing_run_folder_is_never_overwritten_silently(tmp_path):
    out = tmp_path / "run"
    omopso_rl("run", "--env", "mo-swimmer-v5", "--out", out, *TINY)
    before = (out / "front.csv").read_text()
    result = omopso_rl(
        "run", "--env", "mo-swimmer-v5", "--seed", 9, "--out", out, *TINY, check=False
    )
    assert result.returncode == 2 and "already exists" in result.stderr
    assert (out / "front.csv").read_text() == before
    omopso_rl("run", "--env", "mo-swimmer-v5", "--seed", 9, "--out", out, "--force", *TINY)
    assert (out / "front.csv").read_text() != before


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--env", "mo-nothing-v0", "--out", "{tmp}/x"], "unknown environment"),
        (["run", "--algorithm", "pso", "--out", "{tmp}/x"], "unknown algorithm"),
        (["run", "--pop-size", "0", "--out", "{tmp}/x"], "pop_size must be at least 2"),
        (["run", "--episodes", "two", "--out", "{tmp}/x"], "not an integer"),
        (["run", "--gamma", "1.5", "--out", "{tmp}/x"], "[0, 1]"),
        (["run", "--option", "nonsense=1", "--generations", "0", "--out", "{tmp}/x"], "option"),
        (["evaluate", "{tmp}/missing"], "no such directory"),
        (["evaluate", "{tmp}"], "not a complete run folder"),
    ],
)
@pytest.mark.slow
def test_bad_input_gives_one_line_and_non_zero_exit(tmp_path, args, message):
    result = omopso_rl(*[a.format(tmp=tmp_path) for a in args], check=False)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) <= 2  # argparse adds a usage line
    assert not (tmp_path / "x").exists()


def _help(parser, command):
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[command].format_help()


def test_a_command_line_builds_only_its_sub_command_with_the_same_options():
    everything = build_parser(every=True)
    names = [a for a in everything._actions if isinstance(a, argparse._SubParsersAction)][0]
    for command in names.choices:
        alone = build_parser(command)
        assert _help(alone, command) == _help(everything, command)
        others = [name for name in names.choices if name != command]
        # the others are there by name (the same choices in errors), without their options
        assert all(_help(alone, name) != _help(everything, name) for name in others)


@pytest.mark.slow  # three interpreters importing the package
def test_a_sub_command_loads_only_what_it_runs():
    probe = (
        "import sys; from omopso_rl.cli import build_parser; build_parser({!r}); "
        "print('omopso_rl.report' in sys.modules)"
    )
    loaded = {
        command: subprocess.run(
            [sys.executable, "-c", probe.format(command)], capture_output=True, text=True
        ).stdout.strip()
        for command in ("envs", "report", None)
    }
    # without a sub-command (omopso-rl --help) none is loaded: their summaries are the cli's
    assert loaded == {"envs": "False", "report": "True", None: "False"}
