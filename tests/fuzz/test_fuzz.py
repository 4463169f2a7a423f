"""Fuzz tests: bad values for every option of every sub-command, and mutated study files.

Every bad value must give exit code 2 and one line on stderr, never a traceback. The values
are generated per kind of option (wrong type, empty, negative, zero, non-finite, huge,
path-like); the test fails for an option it has no bad values for, so a new option cannot go
unfuzzed. Each command is given a valid, tiny base invocation, so that a value wrongly
accepted shows as exit code 0 in seconds instead of a long run.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import shutil
import textwrap
from pathlib import Path

import pytest

from omopso_rl.cli import build_parser, main
from omopso_rl.core.envs import missing_packages
from omopso_rl.core.errors import UserError
from omopso_rl.study import load_study

# Bad values per option type (the ``type`` of the argparse action, by name).
WRONG = ["abc", ""]
BY_TYPE = {
    "positive_int": [*WRONG, "-1", "0", "1.5", "nan", "inf", "1e3"],
    "non_negative_int": [*WRONG, "-1", "1.5", "nan", "inf"],
    # "" is no mistake here: no hidden layer, a linear policy
    "int_tuple": ["abc", "0", "-1", "4,,x", "4,,4", "4,", ",4", "1.5", "100000,100000"],
    "float_pair": [
        *[*WRONG, "1", "-inf,inf", "nan,1", "2,1", "1,1", "1e999,1e999", "a,b", "-1,,1"],
        "-1e308,1e308",
    ],
    "unit_float": [*WRONG, "-1", "1.5", "nan", "inf", "-inf"],
    "open_unit_float": [*WRONG, "0", "1", "-1", "nan", "inf"],
    "key_value": [*WRONG, "=1", "c1=abc", "c1=NaN", "c1=-1", "c1=[1,2,3]", "bogus=1", "c1=1e999"],
    "_names": ["", ",", " , ", "nope", "mo-swimmer-v5,mo-swimmer-v5"],
    "positive_float": [*WRONG, "0", "-1", "nan", "inf", "-inf"],
    "frame_size": [*WRONG, "320", "axb", "0x0", "1x1", "320x", "99999x99999", "9" * 30 + "x2"],
}
HUGE = "9" * 30
# Environments that omopso-rl envs lists but whose optional packages this machine lacks.
UNINSTALLED = [
    env_id
    for env_id in ("mo-lunar-lander-v3", "mo-supermario-v0", "mo-highway-v0")
    if missing_packages(env_id)[0]
]
# Options where a huge number is a valid (if pointless) choice: capped, a cap beyond the limit,
# or (report --trials) every trial.
HUGE_IS_VALID = {"workers", "max_episode_steps", "first_trials"}
BY_DEST = {
    "env": ["", "nope", "mo-swimmer", "../x", *UNINSTALLED],
    "algorithm": ["", "nope", "NSGA2"],
    "activation": ["", "nope", "TANH"],
    "observation_filter": ["", "nope", "MEAN-STD"],
    "obs_std_floor": ["", "x", "-1", "nan", "inf"],
    "alive_shift": ["", "x", "-1", "nan", "inf"],
    "history": ["", "{dir}", "{missing}/history.csv"],  # a folder, no name, no such folder
    "gamma": ["", "x", "-0.5", "1.5", "nan"],  # 0 is a discount a run may take
    "option": ["", "=1", "nope"],  # no KEY=VALUE (run), no ALGORITHM.KEY=VALUE (study)
    "shard": ["", "x", "2/2", "3/2", "1/0", "-1/2", "1/2/3"],  # shards count from 0
    "ref_points": ["", "x", "mo-swimmer-v5", "mo-swimmer-v5=1", "mo-swimmer-v5=1,nan", "nope=1,2"],
    "protocol": ["", "nope", "PAPER"],
    "address": ["x:1", ""],  # with the local executor
    "out": ["", "{file}/sub"],
    "policies": ["", "abc", "-1", "99", "1,,x", "0,,1", "0,", "knees"],
    "envs": ["mo-swimmer-v5,", *UNINSTALLED],
    "algorithms": ["nsga2,,moead"],
    "reference": ["", "nope", "NSGA2"],  # not an algorithm of the results
    "labels": ["", ",", "a", "a,a"],  # compare: one per study folder, distinct
    "reuse": ["", "{missing}", "{file}", "{dir}", "{foreign}", "{results}"],
}
OUT_BY_COMMAND = {
    "run": ["{file}", "{foreign}"],
    "evaluate": ["{dir}", "{foreign_csv}"],
    "stats": ["{dir}", "{foreign_json}"],
    "report": ["{file}", "{foreign}"],
    "compare": ["{file}", "{foreign}"],
    "study": ["{file}", "{foreign}"],
    "sensitivity": ["{file}", "{foreign}"],
    "render": ["{file}", "{foreign}"],
}
POSITIONALS = {
    "run_dir": ["", "{missing}", "{file}", "{dir}", "{foreign}"],
    "study_file": ["", "{missing}", "{dir}", "{binary}", "{latin1}", "{file}"],
    "sensitivity_file": ["", "{missing}", "{dir}", "{binary}", "{latin1}", "{file}", "{study}"],
    "results_dir": ["", "{missing}", "{file}", "{dir}", "{foreign}"],
    "studies": ["", "{missing}", "{file}", "{dir}", "{foreign}"],
    "table": ["", "{missing}", "{dir}", "{binary}", "{file}", "{foreign_csv}"],
}
TINY_RUN = ["--pop-size", "4", "--generations", "1", "--episodes", "1"]
TINY_RUN += ["--max-episode-steps", "10", "--quiet"]
STUDY = """
[study]
name = "fuzz"
seed = 3
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2", "moead"]
trials = 1

[run]
pop_size = 4
generations = 1
episodes = 1
max_episode_steps = 10
hidden = [4, 4]
bounds = [-1.0, 1.0]
gamma = 1.0

[algorithm_options.moead]
n_neighbors = 3
prob_neighbor_mating = 0.9

[execution]
workers = 1
executor = "local"
"""
SENSITIVITY = """
[sensitivity]
name = "fuzz"
seed = 3
algorithms = ["omopso"]
environments = ["zdt1"]
replicates = 1
trajectories = 2

[run]
evaluations = 40

[parameters]
pop_size = [4, 8]
c1 = [1.0, 2.0]
inertia.end = [0.0, 0.2]

[execution]
workers = 1
"""


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser(every=True)
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    from omopso_rl.run.folder import write_run
    from omopso_rl.run.runner import RunSpec
    from omopso_rl.run.runner import run as run_spec

    root = tmp_path_factory.mktemp("fuzz")
    (root / "file").write_text("x = \n")
    (root / "dir").mkdir()
    (root / "foreign").mkdir()
    (root / "foreign" / "notes.txt").write_text("mine")
    (root / "foreign.csv").write_text("a,b\n1,2\n")
    (root / "foreign.json").write_text('{"a": 1}')
    (root / "binary").write_bytes(bytes(range(256)) * 4)
    (root / "latin1.toml").write_bytes(STUDY.replace('"fuzz"', '"f\xfczz"').encode("latin-1"))
    (root / "study.toml").write_text(textwrap.dedent(STUDY))
    (root / "sensitivity.toml").write_text(textwrap.dedent(SENSITIVITY))
    (root / "table.csv").write_text(
        "env,algorithm,trial,indicator,value\ne,omopso,0,hv,1\ne,nsga2,0,hv,2\n"
    )
    spec = RunSpec(
        "mo-swimmer-v5", "nsga2", pop_size=4, generations=1, episodes=1, max_episode_steps=10
    )
    write_run(root / "results" / "run", run_spec(spec))
    shutil.copytree(root / "results", root / "results2")  # compare's second study
    return {
        "root": root,
        "file": root / "file",
        "dir": root / "dir",
        "foreign": root / "foreign",
        "foreign_csv": root / "foreign.csv",
        "foreign_json": root / "foreign.json",
        "binary": root / "binary",
        "latin1": root / "latin1.toml",
        "missing": root / "missing",
        "study": root / "study.toml",
        "sensitivity": root / "sensitivity.toml",
        "table": root / "table.csv",
        "results": root / "results",
        "results2": root / "results2",
        "run": root / "results" / "run",
    }


def base(command: str, paths: dict, tmp: Path) -> dict[str, list[str]]:
    """Positional arguments and options of a valid, tiny invocation of ``command``."""
    return {
        "run": {"": [], "opts": ["--out", str(tmp / "new-run"), *TINY_RUN]},
        "evaluate": {"": [str(paths["run"])], "opts": ["--episodes", "1"]},
        "study": {"": [str(paths["study"])], "opts": ["--out", str(tmp / "new-study"), "--quiet"]},
        "sensitivity": {
            "": [str(paths["sensitivity"])],
            "opts": ["--out", str(tmp / "new-sensitivity"), "--quiet"],
        },
        "report": {"": [str(paths["results"])], "opts": ["--out", str(tmp / "new-report")]},
        "compare": {
            "": [str(paths["results"]), str(paths["results2"])],
            "opts": ["--out", str(tmp / "new-comparison")],
        },
        "stats": {"": [str(paths["table"])], "opts": []},
        "envs": {"": [], "opts": []},
        "held-out": {"": [str(paths["results"])], "opts": ["--quiet"]},
        "render": {
            "": [str(paths["run"])],
            "opts": ["--out", str(tmp / "new-videos"), "--quiet", "--size", "16x12"]
            + ["--max-episode-steps", "2", "--fps", "5"],
        },
    }[command]


def bad_values(command: str, action: argparse.Action) -> list[str]:
    """The generated bad values of one option (or positional) of ``command``."""
    if isinstance(action, argparse._StoreTrueAction):
        return ["yes"]  # --flag=yes
    if not action.option_strings:
        return POSITIONALS[action.dest]
    values: list[str] = []
    if action.choices is not None:
        values += ["abc", "", str(next(iter(action.choices))).upper() + "X"]
    kind = getattr(action.type, "__name__", None)
    if kind in BY_TYPE:
        values += BY_TYPE[kind]
        if kind.endswith("int") and action.dest not in HUGE_IS_VALID:
            values.append(HUGE)
    values += BY_DEST.get(action.dest, [])
    if action.dest == "out":
        values += OUT_BY_COMMAND[command]
    if not values:
        raise AssertionError(f"no bad values for {command} {action.option_strings}")
    return values


def cases():
    for command, parser in subcommands().items():
        for action in parser._actions:
            # a deprecated alias (hidden from --help) says so before its error: test_names.py
            if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
                continue
            for value in bad_values(command, action):
                yield command, action, value


def invocation(command, action, value, paths, tmp) -> list[str]:
    value = value.format(**{k: v for k, v in paths.items()})
    given = base(command, paths, tmp)
    positionals, options = list(given[""]), list(given["opts"])
    if not action.option_strings:
        index = [a.dest for a in subcommands()[command]._actions if not a.option_strings]
        positionals[index.index(action.dest) - 0] = value
        return [command, *positionals, *options]
    flag = action.option_strings[-1]
    extra = []
    if command == "run" and action.dest == "option":
        extra = ["--algorithm", "omopso"]
    if action.dest == "address":
        extra = ["--executor", "local"]
    return [command, *positionals, *options, *extra, f"{flag}={value}"]


@pytest.mark.slow
def test_every_option_of_every_command_refuses_bad_values(paths, tmp_path, capsys):
    checked = 0
    failures = []
    for command, action, value in cases():
        argv = invocation(command, action, value, paths, tmp_path)
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code
        except Exception as error:  # a traceback in the real program
            code = f"{type(error).__name__}: {error}"
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        if code != 2 or len(lines) != 1 or "Traceback" in err:
            failures.append(f"{argv}: exit {code}, stderr {err!r}")
        checked += 1
    assert not failures, f"{len(failures)} of {checked}:\n" + "\n".join(failures[:40])
    # the generated set covers every option of every command
    assert checked > 200
    for created in (
        "new-run",
        "new-study",
        "new-report",
        "new-comparison",
        "new-sensitivity",
        "new-videos",
    ):
        assert not (tmp_path / created).exists(), created
    # the valid invocation that compare's bad values start from works (so each refusal above
    # is the bad value's)
    given = base("compare", paths, tmp_path)
    assert main(["compare", *given[""], *given["opts"]]) == 0
    assert (tmp_path / "new-comparison" / "comparison.md").is_file()


# --------------------------------------------------------------------------------------------
# The study file

TOKENS = [
    "true",
    "false",
    "-1",
    "0",
    "1e309",
    "inf",
    "-inf",
    "nan",
    '"x"',
    '""',
    "[]",
    "[1, 2, 3]",
    "{}",
    "9999999999999999",
    "100000000",
    "1099511627776",
    "1.5",
    '"mo-nothing-v0"',
    '["nsga2", "nsga2"]',
    "[true, 2]",
    '[-1.0, "a"]',
    "[[1]]",
    '"\\u00ff"',
    "2024-01-01",
]


def mutate(text: str, rng: random.Random) -> bytes:
    """``text`` with one to three random edits (values, lines, keys, sections, counts, bytes)."""
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        kind = rng.randrange(8)
        i = rng.randrange(len(lines))
        if kind == 0 and "=" in lines[i]:
            key = lines[i].split("=")[0]
            lines[i] = f"{key}= {rng.choice(TOKENS)}"
        elif kind == 1:
            del lines[i]
        elif kind == 2:
            lines.insert(i, lines[i])
        elif kind == 3 and "=" in lines[i]:
            lines[i] = lines[i].replace(" =", "x =", 1)
        elif kind == 4 and lines[i].startswith("["):
            lines[i] = lines[i].replace("]", "s]", 1)
        elif kind == 5:
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == 6:
            lines[i] = lines[i][: rng.randrange(len(lines[i]) + 1)]
        elif kind == 7:  # a count grown huge: sizes must be checked before anything is built
            counts = [j for j, line in enumerate(lines) if re.fullmatch(r"\w+ = \d+", line)]
            if counts:
                j = rng.choice(counts)
                key, value = lines[j].split(" = ")
                lines[j] = f"{key} = {int(value) * 10 ** rng.choice([4, 8, 12])}"
        if not lines:
            lines = [""]
    data = "\n".join(lines).encode()
    if rng.random() < 0.15:  # raw bytes, often not UTF-8
        at = rng.randrange(len(data) + 1)
        data = data[:at] + bytes(rng.randrange(256) for _ in range(3)) + data[at:]
    return data


@pytest.mark.slow
def test_mutated_study_files_load_or_fail_in_one_line(tmp_path, capsys):
    rng = random.Random(2024)
    valid = errors = 0
    for k in range(300):
        path = tmp_path / f"m{k}.toml"
        path.write_bytes(mutate(textwrap.dedent(STUDY), rng))
        try:
            study = load_study(path)
        except UserError as error:
            message = str(error)
            assert "\n" not in message and message, (path.read_bytes(), message)
            assert str(path) in message, (path.read_bytes(), message)
            errors += 1
            if k % 10 == 0:  # the command gives the same one line, exit code 2
                code = main(["study", str(path), "--out", str(tmp_path / "o"), "--quiet"])
                err = capsys.readouterr().err
                assert code == 2 and len(err.strip().splitlines()) == 1, err
                assert not (tmp_path / "o").exists()
            continue
        # a mutation that still makes a valid study: every job is well defined
        valid += 1
        assert study.trials >= 1 and study.pop_size >= 2 and study.jobs()
        for job in study.jobs()[:2]:
            study.spec(job).check_settings()
    assert valid > 10 and errors > 100  # both outcomes were exercised


@pytest.mark.slow
def test_mutated_sensitivity_files_load_or_fail_in_one_line(tmp_path, capsys):
    from omopso_rl.sensitivity import load

    rng = random.Random(2025)
    valid = errors = 0
    for k in range(200):
        path = tmp_path / f"m{k}.toml"
        path.write_bytes(mutate(textwrap.dedent(SENSITIVITY), rng))
        try:
            sensitivity = load(path)
        except UserError as error:
            message = str(error)
            assert "\n" not in message and message, (path.read_bytes(), message)
            assert str(path) in message, (path.read_bytes(), message)
            errors += 1
            if k % 20 == 0:  # the command gives the same one line, exit code 2
                code = main(["sensitivity", str(path), "--out", str(tmp_path / "o"), "--quiet"])
                err = capsys.readouterr().err
                assert code == 2 and len(err.strip().splitlines()) == 1, err
                assert not (tmp_path / "o").exists()
            continue
        # a mutation that still makes a valid analysis: every job is well defined
        valid += 1
        assert sensitivity.jobs()
        for job in sensitivity.jobs()[:3]:
            sensitivity.spec(job).check_settings()
    assert valid > 10 and errors > 50  # both outcomes were exercised


# --------------------------------------------------------------------------------------------
# The run folder that render reads

JSON_VALUES = [None, True, -1, 0, 1.5, 10**30, "x", "", [], {}, [1, 2], "mo-hopper-v5", "zdt1"]


def mutate_run_folder(folder: Path, rng: random.Random) -> None:
    """One to three random edits of ``folder``'s config.json and front.csv: values replaced,
    keys removed, the text cut short, a row of the front edited, raw bytes inserted."""
    config_path, front_path = folder / "config.json", folder / "front.csv"
    for _ in range(rng.randint(1, 3)):
        kind = rng.randrange(6)
        config = json.loads(config_path.read_text())
        keys = list(config)
        if kind == 0:
            config[rng.choice(keys)] = rng.choice(JSON_VALUES)
            config_path.write_text(json.dumps(config))
        elif kind == 1:
            del config[rng.choice(keys)]
            config_path.write_text(json.dumps(config))
        elif kind == 2 and isinstance(config.get("policy"), dict):
            policy = config["policy"]
            policy[rng.choice(list(policy))] = rng.choice(JSON_VALUES)
            config_path.write_text(json.dumps(config))
        elif kind == 3:
            lines = front_path.read_text().splitlines()
            i = rng.randrange(len(lines))
            lines[i] = rng.choice(["", "x,y", "1e999,0", "nan,nan", lines[i] + ",1", "1"])
            front_path.write_text("\n".join(lines) + "\n")
        elif kind == 4:
            text = config_path.read_bytes()
            config_path.write_bytes(text[: rng.randrange(len(text) + 1)])
            return  # no longer JSON: later edits would not parse it
        else:
            text = config_path.read_bytes()
            at = rng.randrange(len(text) + 1)
            config_path.write_bytes(
                text[:at] + bytes(rng.randrange(256) for _ in range(3)) + text[at:]
            )
            return


@pytest.mark.slow
def test_mutated_run_folders_render_or_fail_in_one_line(paths, tmp_path, capsys):
    import shutil

    rng = random.Random(2026)
    rendered = errors = 0
    for k in range(60):
        folder = tmp_path / f"run{k}"
        shutil.copytree(paths["run"], folder)
        mutate_run_folder(folder, rng)
        out = tmp_path / f"videos{k}"
        argv = ["render", str(folder), "--out", str(out), "--quiet", "--size", "16x12"]
        try:
            code = main([*argv, "--max-episode-steps", "2", "--fps", "5"])
        except SystemExit as exit_:
            code = exit_.code
        err = capsys.readouterr().err
        assert "Traceback" not in err, (k, err)
        if code == 0:
            rendered += 1
            assert (out / "index.json").is_file()
            continue
        assert code == 2 and len(err.strip().splitlines()) == 1, (k, code, err)
        assert not out.exists()
        errors += 1
    assert rendered >= 2 and errors > 20  # both outcomes were exercised (each value checked)


# --------------------------------------------------------------------------------------------
# Damaged run folders and study folders

CELLS = ["nan", "inf", "-inf", "1e999", "abc", "", "1+2j", "0x10", "1e308", "-0", "3"]
CSV_FILES = ("front.csv", "history.csv", "history_fronts.csv", "held_out.csv")


def _damage_csv(data: bytes, rng: random.Random) -> bytes:
    lines = data.decode("utf-8", "replace").splitlines()
    kind = rng.randrange(5)
    i = rng.randrange(len(lines))
    cells = lines[i].split(",")
    if kind == 0:  # one value
        cells[rng.randrange(len(cells))] = rng.choice(CELLS)
    elif kind == 1:  # a value too few
        cells = cells[:-1]
    elif kind == 2:  # a value too many
        cells.append(rng.choice(CELLS))
    elif kind == 3:  # a line lost
        del lines[i]
        return "\n".join(lines).encode()
    else:  # a line twice
        lines.insert(i, lines[i])
        return "\n".join(lines).encode()
    lines[i] = ",".join(cells)
    return ("\n".join(lines) + "\n").encode()


def _damage_json(data: bytes, rng: random.Random) -> bytes:
    import json

    try:
        value = json.loads(data)
    except ValueError:
        return data[: rng.randrange(len(data) + 1)]
    if not isinstance(value, dict) or not value or rng.random() < 0.2:
        return rng.choice([b"[]", b"null", b'"x"', b"{", data[: len(data) // 2]])
    key = rng.choice(sorted(value))
    if rng.random() < 0.3:
        del value[key]
    else:
        value[key] = rng.choice(
            [None, -1, 0, 1.5, "x", [], {}, [1, 2, 3], True, 1e300, float("nan"), "mo-nope-v0"]
        )
    return json.dumps(value).encode()


def _damage_npz(path: Path, rng: random.Random) -> None:
    import numpy as np

    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    kind = rng.randrange(6)
    key = rng.choice(sorted(arrays))
    if kind == 0:
        del arrays[key]
    elif kind == 1:
        arrays["weights"] = arrays["weights"][:, :-1]
    elif kind == 2:
        arrays["weights"] = arrays["weights"][:-1]
    elif kind == 3:
        arrays[key] = np.array(rng.choice([np.nan, -1, 0, 7, 1e300]))
    elif kind == 4:
        arrays["weights"] = arrays["weights"].astype(rng.choice([complex, str, bool, np.float32]))
    else:
        arrays[key] = np.array(rng.choice(["x", "tanh", "box"]))
    np.savez(path, **arrays)


def damage_run(folder: Path, rng: random.Random) -> str:
    """One random damage to the run folder ``folder``; what it was, for messages."""
    names = sorted(p.name for p in folder.iterdir())
    name = rng.choice(names)
    path = folder / name
    kind = rng.randrange(10)
    if kind == 0:
        path.unlink()
        return f"{name} removed"
    if kind == 1:
        data = path.read_bytes()
        path.write_bytes(data[: rng.randrange(len(data) + 1)])
        return f"{name} truncated"
    if kind == 2:
        path.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64))))
        return f"{name} garbage"
    if name in CSV_FILES:
        path.write_bytes(_damage_csv(path.read_bytes(), rng))
        return f"{name} edited"
    if name == "config.json":
        path.write_bytes(_damage_json(path.read_bytes(), rng))
        return f"{name} edited"
    if name == "policies.npz":
        _damage_npz(path, rng)
        return f"{name} edited"
    path.write_bytes(b"")
    return f"{name} emptied"


def _copy(source: Path, target: Path) -> Path:
    import shutil

    shutil.copytree(source, target)
    return target


def _command(argv: list[str], capsys) -> tuple[object, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit_:
        code = exit_.code
    except Exception as error:  # a traceback in the real program
        code = f"{type(error).__name__}: {error}"
    return code, capsys.readouterr().err


@pytest.mark.slow
def test_damaged_run_folders_load_or_fail_in_one_line(paths, tmp_path, capsys):
    """``evaluate`` and ``held-out`` on a damaged copy of a real run folder: the run is read, or
    one error line naming the folder, never a traceback."""
    from omopso_rl.run.folder import load_run

    rng = random.Random(7)
    valid = errors = 0
    failures = []
    for k in range(120):
        folder = _copy(paths["run"], tmp_path / f"r{k}")
        what = damage_run(folder, rng)
        try:
            load_run(folder)
            valid += 1
            continue_ok = True
        except UserError as error:
            message = str(error)
            if "\n" in message or str(folder) not in message:
                failures.append(f"{what}: {message!r}")
            errors += 1
            continue_ok = False
        except Exception as error:
            failures.append(f"{what}: {type(error).__name__}: {error}")
            continue
        if k % 6:
            continue
        code, err = _command(["evaluate", folder, "--episodes", "1", "--workers", "1"], capsys)
        lines = err.strip().splitlines()
        if continue_ok and code not in (0, 2) or not continue_ok and code != 2:
            failures.append(f"{what}: evaluate exit {code}, {err!r}")
        elif code == 2 and (len(lines) != 1 or "Traceback" in err):
            failures.append(f"{what}: evaluate {err!r}")
        code, err = _command(
            ["held-out", folder, "--held-out-episodes", "1", "--force", "--quiet"], capsys
        )
        errors_ = [line for line in err.splitlines() if line.startswith("omopso-rl: error:")]
        if not isinstance(code, int) or "Traceback" in err or (code != 0 and not errors_):
            failures.append(f"{what}: held-out exit {code}, {err!r}")
    assert not failures, "\n".join(failures[:20])
    assert valid > 5 and errors > 60  # both outcomes were exercised


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """A small synthetic study (two algorithms, two trials, held-out returns)."""
    import json

    from test_report import write_synthetic_run

    root = tmp_path_factory.mktemp("small-study") / "study"
    for algorithm in ("omopso", "nsga2"):
        for trial in range(2):
            write_synthetic_run(root, "mo-swimmer-v5", algorithm, trial)
    (root / "study.json").write_text(json.dumps({"identity": {"name": "s", "trials": 2}}))
    (root / "budgets.csv").write_text("env,algorithm,trial,evaluations\n")
    return root


def damage_study(root: Path, rng: random.Random) -> str:
    """One random damage to a study folder: a run's file, study.json, or files removed."""
    kind = rng.randrange(8)
    if kind == 0:
        (root / "study.json").write_bytes(_damage_json((root / "study.json").read_bytes(), rng))
        return "study.json edited"
    if kind == 1:
        (root / "study.json").write_bytes(bytes(rng.randrange(256) for _ in range(20)))
        return "study.json garbage"
    if kind == 2:
        runs = sorted(p for p in (root / "runs").rglob("trial_*"))
        for run in rng.sample(runs, rng.randint(1, len(runs))):
            (run / "config.json").unlink()
        return "config.json of some runs removed"
    runs = sorted(p for p in (root / "runs").rglob("trial_*"))
    descriptions = []
    for run in rng.sample(runs, rng.randint(1, 2)):
        descriptions.append(f"{run.relative_to(root)}: {damage_run(run, rng)}")
    return "; ".join(descriptions)


@pytest.mark.slow
def test_damaged_study_folders_report_or_fail_in_one_line(small_study, tmp_path, capsys):
    """``report`` of a damaged study: a report (damaged runs skipped, each with one warning)
    or one error line, never a traceback, and never a half-written report folder."""
    from omopso_rl.report.loading import load_results

    rng = random.Random(11)
    reported = refused = skipped = 0
    failures = []
    for k in range(80):
        root = _copy(small_study, tmp_path / f"s{k}")
        what = damage_study(root, rng)
        warnings: list[str] = []
        try:
            load_results(root, warn=warnings.append)
            skipped += bool(warnings)
        except UserError as error:
            refused += 1
            if "\n" in str(error):
                failures.append(f"{what}: {error!r}")
        except Exception as error:
            failures.append(f"{what}: {type(error).__name__}: {error}")
            continue
        if k % 10:  # the whole report (figures and page included) on every tenth
            continue
        out = tmp_path / f"report{k}"
        returns = ["--returns", "training"] if k % 8 else []
        code, err = _command(["report", root, "--out", out, *returns], capsys)
        lines = err.strip().splitlines()
        if code == 0:
            reported += 1
            if not all(line.startswith("omopso-rl: warning:") for line in lines):
                failures.append(f"{what}: report exit 0, {err!r}")
            if not (out / "index.html").is_file():
                failures.append(f"{what}: report exit 0 without index.html")
        elif code == 2 and len(lines) >= 1 and lines[-1].startswith("omopso-rl: error:"):
            if "Traceback" in err or not all("omopso-rl: " in line for line in lines):
                failures.append(f"{what}: report {err!r}")
            if out.exists():
                failures.append(f"{what}: a refused report left {out}")
        else:
            failures.append(f"{what}: report exit {code}, {err!r}")
    assert not failures, "\n".join(failures[:20])
    assert reported >= 3 and refused >= 3 and skipped >= 20  # every outcome was exercised
