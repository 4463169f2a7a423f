"""The run settings declared once (omopso_rl.core.run_settings) and config.json read and written by one
module (omopso_rl.run.config): everything derived from the declaration agrees with it."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from omopso_rl.cli import build_parser
from omopso_rl.commands.study import OVERRIDES
from omopso_rl.core import run_settings as settings_module
from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.core.run_settings import (
    DEFAULTS,
    RUN_SETTINGS,
    SETTINGS,
    RunSettings,
    Setting,
    checked,
    recorded,
)
from omopso_rl.evaluation import EvaluationSettings
from omopso_rl.run.config import VERSION_1_SETTINGS, RunConfig, new_config
from omopso_rl.run.runner import RunSpec
from omopso_rl.study import SCHEMA, Study

# A value out of range (or of the wrong type) for each declared setting, and the words the
# one-line error must hold.
BAD = {
    "pop_size": (1, "pop_size must be at least 2, got 1"),
    "generations": (-1, "generations must be at least 0"),
    "episodes": (0, "episodes must be at least 1, got 0"),
    "max_episode_steps": (0, "max_episode_steps must be at least 1"),
    "hidden": ([4, 0], "hidden must be a list of positive integers"),
    "activation": (3, "activation must be a string"),
    "bounds": ([1.0, -1.0], "bounds must satisfy low < high"),
    "gamma": (1.5, "gamma must be a number in [0, 1], got 1.5"),
    "engine": (7, "engine must be a string"),
    "held_out_episodes": (-1, "held_out_episodes must be at least 0"),
    "observation_filter": (3, "observation_filter must be a string"),
    "obs_std_floor": (-0.5, "obs_std_floor must be a number in [0, inf], got -0.5"),
    "alive_shift": (-1, "alive_shift must be a number in [0, inf], got -1"),
    "seed": (2**63, "seed must be at most"),
    "workers": (0, "workers must be at least 1"),
    "trial": (-2, "trial must be at least 0"),
    "trial_seed": (-1, "trial_seed must be at least 0"),
}


def test_every_declared_setting_has_a_bad_value_here():
    assert set(BAD) == set(SETTINGS)


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_spec_refuses_each_setting_out_of_range_in_one_line(name):
    value, message = BAD[name]
    with pytest.raises(UserError) as caught:
        RunSpec("zdt1", "nsga2", **{name: value}).check()
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_the_defaults_are_the_declared_ones_everywhere():
    spec = RunSpec("mo-swimmer-v5")
    for name, setting in SETTINGS.items():
        assert getattr(spec, name) == setting.default, name
    assert spec.pop_size == 20 and spec.hidden == (4, 4, 4) and spec.engine == "fast"
    assert EvaluationSettings("x").hidden == DEFAULTS.hidden
    assert PolicySpec(1, "continuous", 1).hidden == DEFAULTS.hidden
    study = Study(name="s", seed=0, environments=("zdt1",), algorithms=("nsga2",), trials=1)
    assert study.shared() == DEFAULTS.shared()


def test_the_study_schema_and_table_come_from_the_declaration():
    assert list(SCHEMA["run"]) == list(RUN_SETTINGS)
    assert SCHEMA["run"]["gamma"] == ((int, float), "a number")
    assert RunSettings.from_table({"gamma": 1, "hidden": [8]}) == RunSettings(
        gamma=1.0, hidden=(8,)
    )
    with pytest.raises(UserError, match=r"^problems\.zdt1\.episodes must be at least 1"):
        checked({"episodes": 0}, "problems.zdt1")


def test_the_run_command_has_an_option_per_setting_with_its_default():
    parser = build_parser("run")
    run = parser._subparsers._group_actions[0].choices["run"]  # type: ignore[union-attr]
    options = {action.dest: action for action in run._actions}
    for name, setting in SETTINGS.items():
        if setting.help:
            assert options[name].default == setting.default, name
    args = run.parse_args(["--out", "x", "--hidden", "8,8", "--bounds=-2,2", "--gamma", "0.5"])
    assert (args.hidden, args.bounds, args.gamma) == ((8, 8), (-2.0, 2.0), 0.5)
    # study overrides every setting of its file's [run] table (the job's own, seed, apart)
    assert {s.name for s in OVERRIDES} == {n for n, s in SETTINGS.items() if s.help} - {"seed"}


def test_a_setting_declared_later_is_recorded_only_away_from_its_default(monkeypatch):
    later = Setting("int", 3, "a later setting", minimum=0, name="later")
    monkeypatch.setitem(settings_module.SETTINGS, "later", later)
    assert not recorded("later", 3) and recorded("later", 4)
    assert recorded("pop_size", 20) and recorded("objective_names", None)


def _spec(**changes) -> RunSpec:
    return RunSpec(
        "mo-swimmer-v5",
        "nsga2",
        pop_size=6,
        episodes=2,
        seed=7,
        max_episode_steps=30,
        gamma=0.5,
        hidden=(3, 2),
        trial=1,
        **changes,
    )


def test_config_json_keeps_the_order_and_values_of_version_1():
    spec = _spec()
    config = new_config(spec, objective_names=["a", "b"], n_var=10)
    assert list(config) == [*VERSION_1_SETTINGS, "objective_names", "n_var"]
    assert config["hidden"] == [3, 2] and config["bounds"] == [-1.0, 1.0]
    assert config["engine"] == "fast" and "held_out_episodes" not in config
    assert "version" not in config  # a config without one is of version 1
    json.dumps(config, allow_nan=False)


def test_config_json_reads_back_as_the_run_settings():
    spec = _spec(held_out_episodes=3, trial_seed=11)
    config = new_config(spec)
    config["held_out"] = {"episodes": 3, "seed": 1}
    config["paired"] = {"trial_seed": 11}
    read = RunConfig.of(json.loads(json.dumps(config)))
    assert vars(read.run) == vars(spec)  # RunSpec adds no field to the definition
    assert read.version == 1 and not read.minimise
    settings = read.evaluation_settings(workers=3)
    assert settings == EvaluationSettings.of(spec, spec.env_id, workers=3)
    assert read.evaluation_settings(episodes=9, engine="gym").episodes == 9


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"version": 2}, "version 2; this omopso-rl reads version 1"),
        ({"gamma": "x"}, "config.json: gamma must be a number in [0, 1]"),
        ({"seed": -1}, "config.json: seed must be at least 0"),
        ({"hidden": [0]}, "config.json: hidden must be a list of positive integers"),
        ({"held_out": {"episodes": 0}}, "held_out must be an object"),
    ],
)
def test_a_hand_edited_config_is_refused_naming_the_value(changes, message):
    config = {**new_config(_spec()), **changes}
    with pytest.raises(ValueError) as caught:
        RunConfig.of(config)
    assert message in str(caught.value)


def test_a_config_without_a_setting_says_which_when_evaluated():
    read = RunConfig.of({"env_id": "mo-swimmer-v5", "algorithm": "nsga2", "seed": 0})
    with pytest.raises(UserError, match="lacks a run setting: 'episodes'"):
        read.evaluation_settings()


def test_the_declaration_is_frozen_and_every_field_documented():
    for field in fields(RunSettings):
        setting = field.metadata["setting"]
        assert setting.help and setting.kind in settings_module.KINDS, field.name
    with pytest.raises(AttributeError):
        DEFAULTS.pop_size = 3  # type: ignore[misc]
