"""One name per concept: the canonical names work in every command and file, the old names
still load with exactly one deprecation line naming the new one, and ``study --option``
overrides an algorithm's option as ``run --option`` does."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor

from omopso_rl.cli import build_parser
from omopso_rl.commands.common import key_value
from omopso_rl.commands.study import algorithm_option
from omopso_rl.core.errors import UserError
from omopso_rl.sensitivity import load as load_sensitivity
from omopso_rl.study import build_study, load_study, run_study

STUDY = """
[study]
name = "names"
seed = 3
environments = ["zdt1"]
algorithms = ["omopso"]
trials = 1

[run]
pop_size = 4
{budget}

[algorithm_options.omopso]
epsilon = 0.05
"""

SENSITIVITY = """
[sensitivity]
seed = 1
algorithms = ["omopso"]
{environments} = ["zdt1"]
trajectories = 2
levels = 2

[run]
evaluations = 40

[{tables}.zdt1]
evaluations = 60

[parameters]
c2 = [1.0, 2.0]
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def deprecation_lines(err: str) -> list[str]:
    assert "Traceback" not in err, err
    return [line for line in err.splitlines() if "deprecated" in line]


# --------------------------------------------------------------------------------------------
# Environments: --env for one (run), --envs for several (study), `environments` in every file


def test_one_environment_is_env_and_several_are_envs():
    assert build_parser("run").parse_args(["run", "--env", "zdt1", "--out", "x"]).env == "zdt1"
    args = build_parser("study").parse_args(["study", "s.toml", "--out", "x", "--envs", "a,b"])
    assert args.envs == ["a", "b"]


@pytest.mark.parametrize("tables", ["environments", "problems"])
def test_a_sensitivity_file_takes_environments(tmp_path, capsys, tables):
    path = write(tmp_path, "s.toml", SENSITIVITY.format(environments="environments", tables=tables))
    sensitivity = load_sensitivity(path)
    assert sensitivity.problems == ("zdt1",)
    assert sensitivity.runs["zdt1"]["evaluations"] == 60  # the environment's own table
    lines = deprecation_lines(capsys.readouterr().err)
    if tables == "environments":
        assert lines == []
    else:  # the old name of the per-environment tables: one line naming the new one
        assert len(lines) == 1 and "[problems] is now [environments]" in lines[0], lines


def test_a_sensitivity_files_old_problems_key_loads_with_one_deprecation_line(tmp_path, capsys):
    path = write(
        tmp_path, "s.toml", SENSITIVITY.format(environments="problems", tables="environments")
    )
    assert load_sensitivity(path).problems == ("zdt1",)
    err = capsys.readouterr().err
    line = one_line(err, str(path), "sensitivity.problems is now sensitivity.environments")
    assert line.startswith("omopso-rl: deprecated: ")


def test_a_sensitivity_file_with_both_names_is_one_line(tmp_path, capsys):
    text = SENSITIVITY.format(environments="environments", tables="environments")
    text = text.replace("[run]", 'problems = ["zdt1"]\n\n[run]')
    path = write(tmp_path, "s.toml", text)
    with pytest.raises(UserError, match="both 'problems' and 'environments'"):
        load_sensitivity(path)


# --------------------------------------------------------------------------------------------
# The budget: generations or evaluations, in a study file as in a sensitivity file


def test_a_study_takes_its_budget_in_evaluations_as_a_sensitivity_file_does(tmp_path):
    by_evaluations = load_study(write(tmp_path, "e.toml", STUDY.format(budget="evaluations = 14")))
    by_generations = load_study(write(tmp_path, "g.toml", STUDY.format(budget="generations = 2")))
    assert by_evaluations.generations == by_generations.generations == 14 // 4 - 1
    assert by_evaluations.identity() == {**by_generations.identity(), "name": "names"}


def test_a_study_budget_given_twice_or_below_one_population_is_one_line(tmp_path, capsys):
    both = write(tmp_path, "b.toml", STUDY.format(budget="generations = 2\nevaluations = 14"))
    code, _, err = cli(capsys, "study", both, "--out", tmp_path / "out")
    assert code == 2
    one_line(err, "gives both generations and evaluations")
    small = write(tmp_path, "s.toml", STUDY.format(budget="evaluations = 3"))
    code, _, err = cli(capsys, "study", small, "--out", tmp_path / "out")
    assert code == 2
    one_line(err, "run.evaluations must be at least pop_size (4")
    assert not (tmp_path / "out").exists()


def test_study_generations_replaces_the_files_evaluations(tmp_path):
    path = write(tmp_path, "e.toml", STUDY.format(budget="evaluations = 40"))
    assert load_study(path, {"generations": 1}).generations == 1


# --------------------------------------------------------------------------------------------
# The held-out episodes: --held-out-episodes in run, study and held-out


def test_held_out_episodes_is_one_option_in_run_study_and_held_out():
    for argv in (
        ["run", "--out", "x"],
        ["study", "s.toml", "--out", "x"],
        ["held-out", "folder"],
    ):
        args = build_parser(argv[0]).parse_args([*argv, "--held-out-episodes", "3"])
        assert args.held_out_episodes == 3, argv


def test_held_outs_old_episodes_option_still_works_with_one_deprecation_line(capsys):
    args = build_parser("held-out").parse_args(["held-out", "folder", "--episodes", "4"])
    assert args.held_out_episodes == 4
    line = one_line(capsys.readouterr().err, "--episodes is now --held-out-episodes")
    assert line == "omopso-rl: deprecated: --episodes is now --held-out-episodes"
    code, help_text, _ = cli(capsys, "held-out", "--help")
    assert code == 0 and "--held-out-episodes" in help_text.split()
    assert "--episodes" not in help_text.split()  # the old name is not shown


def test_held_out_without_the_old_name_says_nothing_of_it(capsys):
    build_parser("held-out").parse_args(["held-out", "folder"])
    assert capsys.readouterr().err == ""


def test_held_outs_old_option_is_checked_as_the_new_one_is(capsys):
    code, _, err = cli(capsys, "held-out", "folder", "--episodes", "0")
    assert code == 2
    one_line(err, "must be a positive integer")


# --------------------------------------------------------------------------------------------
# study --option ALGORITHM.KEY=VALUE


def test_a_study_option_reads_its_value_as_run_option_does():
    assert algorithm_option("omopso.inertia=0.3,0.3") == (("omopso", "inertia"), [0.3, 0.3])
    assert algorithm_option("omopso.inertia=[0.3,0.3]") == (("omopso", "inertia"), [0.3, 0.3])
    assert algorithm_option("omopso.epsilon=0.01")[1] == key_value("epsilon=0.01")[1]
    # an algorithm given by its factory path keeps its dots
    assert algorithm_option("my.pkg:make_x.epsilon=1") == (("my.pkg:make_x", "epsilon"), 1)


def test_a_study_option_overrides_the_files_algorithm_options(tmp_path):
    path = write(tmp_path, "s.toml", STUDY.format(budget="generations = 1"))
    given = [algorithm_option("omopso.inertia=0.3,0.3")]
    study = load_study(path, {"algorithm_options": given})
    assert study.algorithm_options["omopso"] == {"epsilon": 0.05, "inertia": [0.3, 0.3]}
    assert load_study(path).algorithm_options["omopso"] == {"epsilon": 0.05}


@pytest.mark.parametrize(
    ("option", "fragment"),
    [
        ("epsilon=0.01", "expected ALGORITHM.KEY=VALUE, got 'epsilon=0.01'"),
        ("omopso.epsilon", "expected KEY=VALUE"),
        ("nsga2.epsilon=0.01", "nsga2 is not an algorithm of this study (omopso)"),
        ("omopso.no_such_option=1", "no_such_option"),
    ],
)
def test_a_bad_study_option_is_one_line_and_exit_2(tmp_path, capsys, option, fragment):
    path = write(tmp_path, "s.toml", STUDY.format(budget="generations = 1"))
    out = tmp_path / "out"
    code, _, err = cli(capsys, "study", path, "--out", out, "--option", option, "--quiet")
    assert code == 2
    one_line(err, fragment)
    assert not out.exists()


def test_the_study_option_reaches_every_runs_config(tmp_path, capsys):
    path = write(tmp_path, "s.toml", STUDY.format(budget="generations = 1"))
    args = build_parser("study").parse_args(
        ["study", str(path), "--out", "x", "--option", "omopso.epsilon=0.02"]
    )
    study = build_study(
        {
            "study": {
                "seed": 3,
                "environments": ["zdt1"],
                "algorithms": ["omopso"],
                "trials": 1,
            },
            "run": {"pop_size": 4, "generations": 1},
            "algorithm_options": {"omopso": {"epsilon": 0.05}},
        },
        str(path),
        {"algorithm_options": args.option},
    )
    out = tmp_path / "out"
    result = run_study(study, out, quiet=True, executor=SerialExecutor())
    assert len(result.completed) == 1 and not result.failures
    config = json.loads((out / "runs" / "zdt1" / "omopso" / "trial_00" / "config.json").read_text())
    assert config["algorithm_options"] == {"epsilon": 0.02}
    identity = json.loads((out / "study.json").read_text())
    assert "0.02" in json.dumps(identity)
