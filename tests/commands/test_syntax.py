"""One syntax everywhere: negative numbers and lists in every option, every run setting as a
study option, and an example at the end of each command's --help."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.cli import COMMANDS, EXAMPLES, SUMMARIES, build_parser
from omopso_rl.commands.common import key_value
from omopso_rl.core.run_settings import SETTINGS
from omopso_rl.study import SCHEMA, build_study

STUDY = {
    "study": {"seed": 1, "environments": ["mo-swimmer-v5"], "algorithms": ["omopso"], "trials": 1}
}


def parse(*argv: str) -> argparse.Namespace:
    return build_parser(argv[0]).parse_args(list(argv))


@pytest.mark.parametrize("form", [["--bounds", "-2,2"], ["--bounds=-2,2"]])
def test_a_negative_bound_parses_with_or_without_an_equals_sign(form):
    assert parse("run", *form, "--out", "x").bounds == (-2.0, 2.0)
    assert parse("study", "s.toml", "--out", "x", *form).bounds == (-2.0, 2.0)


def test_negative_numbers_of_every_form_are_values():
    args = parse("run", "--bounds", "-1.5,-0.5", "--option", "epsilon=-1e-3", "--out", "x")
    assert args.bounds == (-1.5, -0.5) and args.option == [("epsilon", -1e-3)]
    with pytest.raises(SystemExit):  # an option that does not exist is still refused
        parse("run", "--no-such-option", "--out", "x")


def test_an_option_takes_a_list_with_or_without_brackets():
    assert key_value("inertia=0.3,0.3") == key_value("inertia=[0.3,0.3]") == ("inertia", [0.3, 0.3])
    assert key_value("epsilon=0.01") == ("epsilon", 0.01)
    assert key_value("variant=plus") == ("variant", "plus")
    with pytest.raises(argparse.ArgumentTypeError):
        key_value("inertia=0.3,,0.3")
    # the list reaches the algorithm as the bracketed form does
    options = dict(parse("run", "--option", "inertia=0.3,0.3", "--out", "x").option)
    make_algorithm("omopso", 4, 2, options)


def test_study_overrides_every_run_setting():
    run_table = {name for name in SCHEMA["run"] if SETTINGS[name].help}
    args = parse("study", "s.toml", "--out", "x")
    assert run_table <= set(vars(args))
    given = parse(
        "study", "s.toml", "--out", "x", "--pop-size", "4", "--hidden", "8,8", "--gamma", "0.9"
    )
    overrides = {name: getattr(given, name) for name in run_table}
    study = build_study(STUDY, "s.toml", {**overrides, "bounds": (-2.0, 2.0)})
    assert (study.pop_size, study.hidden, study.gamma, study.bounds) == (4, (8, 8), 0.9, (-2, 2))
    plain = build_study(STUDY, "s.toml", {name: getattr(args, name) for name in run_table})
    assert plain.pop_size == SETTINGS["pop_size"].default  # an option not given changes nothing


@pytest.mark.parametrize("command", COMMANDS)
def test_every_help_ends_with_an_example(command, capsys):
    name = command.replace("_", "-")
    with pytest.raises(SystemExit):
        build_parser(name).parse_args([name, "--help"])
    text = "".join(capsys.readouterr().out.split())  # argparse wraps lines, at hyphens too
    assert "".join(f"example: {EXAMPLES[command]}".split()) in text
    assert EXAMPLES[command].startswith(f"omopso-rl {name}")


@pytest.mark.parametrize("command", ["run", "study"])
def test_every_run_setting_shows_its_default(command, capsys):
    with pytest.raises(SystemExit):
        build_parser(command).parse_args([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for setting in SETTINGS.values():
        if setting.help and (command == "run" or setting.name in SCHEMA["run"]):
            assert setting.option in text
    assert text.count("(default:") >= len([s for s in SETTINGS.values() if s.help]) - 1


def test_the_top_level_help_lists_the_modules_own_summaries():
    everything = build_parser(every=True)
    action = next(a for a in everything._actions if isinstance(a, argparse._SubParsersAction))
    own = {choice.dest: choice.help for choice in action._choices_actions}
    assert own == {name.replace("_", "-"): text for name, text in SUMMARIES.items()}


def test_the_top_level_help_imports_no_mujoco():
    probe = (
        "import sys\nfrom omopso_rl.cli import main\ntry:\n    main(['--help'])\n"
        "except SystemExit:\n    pass\nprint('mujoco' in sys.modules, 'numpy' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert "render policies of a run folder as videos" in result.stdout
    assert lines[-1] == "False False"


def test_renders_options_show_their_defaults(capsys):
    with pytest.raises(SystemExit):
        build_parser("render").parse_args(["render", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for shown in ("per policy (default: 1)", "seed of the episodes (default: 0)", "(default: mp4)"):
        assert shown in text


def test_evaluates_episode_cap_says_it_is_the_runs(capsys):
    with pytest.raises(SystemExit):
        build_parser("evaluate").parse_args(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: the run's own cap, else the environment's time limit)" in text


def test_one_episode_is_singular():
    from omopso_rl.commands.common import counted

    assert (counted(1, "episode"), counted(2, "episode")) == ("1 episode", "2 episodes")
