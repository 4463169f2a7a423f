"""Settings checked before any work: finite bounds and all-diverged runs, option values,
study files that are not UTF-8, settings that cannot fit, workers capped to the cores, and
the library's evaluation workers.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import cli
from safety_setup import (
    TINY_RUN,
    TINY_STUDY,
    assert_one_line_error,
    no_search,
    write_study,
)

from omopso_rl import study as study_module
from omopso_rl.core.errors import UserError
from omopso_rl.jobs.execution import Execution
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.study import load_study

# --------------------------------------------------------------------------------------------
# (4) bounds, (5) options, (6) study files, (9) sizes


@pytest.mark.parametrize("bounds", ["-inf,inf", "-1,nan", "0,1e999"])
def test_non_finite_bounds_are_refused(tmp_path, capsys, bounds):
    code, _, err = cli(capsys, "run", f"--bounds={bounds}", "--out", tmp_path / "x", *TINY_RUN)
    assert code == 2 and "finite" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("bounds", ["[-inf, inf]", "[-1.0, nan]", "[true, 2]", "[0, 1, 2]"])
def test_study_bounds_must_be_two_finite_numbers(tmp_path, bounds):
    source = write_study(tmp_path, TINY_STUDY + f"bounds = {bounds}\n")
    with pytest.raises(UserError, match="run.bounds") as caught:
        load_study(source)
    assert "\n" not in str(caught.value)


def test_a_run_whose_every_episode_diverged_says_so(tmp_path, capsys):
    code, _, err = cli(
        capsys, "run", "--env", "stub-nan-v0", "--algorithm", "nsga2", "--out", tmp_path / "r",
        *TINY_RUN,
    )  # fmt: skip
    assert code == 0
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "every one of the" in warnings[0]
    config = json.loads((tmp_path / "r" / "config.json").read_text())
    assert len(config["warnings"]) == 1 and "diverged" in config["warnings"][0]
    record = load_run(tmp_path / "r")
    assert record.history["diverged"][-1] == record.history["episodes"][-1]


def test_config_json_is_strict_json(tmp_path):
    spec = RunSpec("stub-continuous-v0", "nsga2", pop_size=2, generations=0, episodes=1)
    record = run_spec(spec)
    record.config["bad"] = float("-inf")
    with pytest.raises(ValueError):
        write_run(tmp_path / "r", record)
    assert not (tmp_path / "r").exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("algorithm", "option", "fragment"),
    [
        ("omopso", "c1=abc", "option 'c1' of algorithm 'omopso' must be a finite number"),
        ("omopso", "inertia=abc", "option 'inertia' of algorithm 'omopso' must be a list"),
        ("omopso", "c1=NaN", "must be a finite number"),
        ("omopso", "c1=Infinity", "must be a finite number"),
        ("omopso", "archive_capacity=true", "must be a finite number"),
        ("moead", "prob_neighbor_mating=5", "must be a finite number in [0.0, 1.0], got 5"),
        ("nsga2", "eliminate_duplicates=3", "must be true or false"),
        ("omopso-plus", "mutated_share=x", "option 'mutated_share' of algorithm 'omopso-plus'"),
    ],
)
def test_option_values_are_type_and_range_checked(
    tmp_path, capsys, monkeypatch, algorithm, option, fragment
):
    no_search(monkeypatch)
    code, _, err = cli(
        capsys, "run", "--algorithm", algorithm, "--option", option, "--out", tmp_path / "x",
        *TINY_RUN,
    )  # fmt: skip
    assert_one_line_error(code, err, fragment)


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        ('[algorithm_options.nsga2]\neliminate_duplicates = "yes"\n', "eliminate_duplicates"),
        ("[algorithm_options.moead]\nprob_neighbor_mating = 5\n", "prob_neighbor_mating"),
    ],
)
def test_option_values_in_study_files_are_checked(tmp_path, table, fragment):
    source = write_study(tmp_path, TINY_STUDY + table)
    with pytest.raises(UserError, match=fragment) as caught:
        load_study(source)
    assert "\n" not in str(caught.value) and str(source) in str(caught.value)


def test_omopso_options_in_a_study_file_are_checked(tmp_path):
    text = TINY_STUDY.replace('["nsga2", "moead"]', '["omopso", "nsga2"]')
    source = write_study(tmp_path, text + '[algorithm_options.omopso]\nc1 = "abc"\n')
    with pytest.raises(
        UserError, match="option 'c1' of algorithm 'omopso' must be a finite number"
    ):
        load_study(source)


def test_a_study_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin.toml"
    path.write_bytes(TINY_STUDY.replace('"tiny"', '"caf\xe9"').encode("latin-1"))
    code, _, err = cli(capsys, "study", path, "--out", tmp_path / "out")
    assert_one_line_error(code, err, "is not UTF-8")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--pop-size", "1000000000"], "of memory"),
        (["--hidden", "100000,100000"], "of memory"),
        (["--episodes", "1000000000000"], "of memory"),
        (["--generations", "100000000000000"], "of memory"),
    ],
)
def test_settings_that_cannot_fit_are_refused(tmp_path, capsys, monkeypatch, args, fragment):
    no_search(monkeypatch)
    code, _, err = cli(capsys, "run", "--out", tmp_path / "x", *TINY_RUN, *args)
    assert_one_line_error(code, err, fragment, "available")


def test_a_study_too_large_to_fit_is_refused(tmp_path):
    source = write_study(tmp_path, TINY_STUDY.replace("pop_size = 6", "pop_size = 1000000000"))
    with pytest.raises(UserError, match="of memory"):
        load_study(source)
    source = write_study(tmp_path, TINY_STUDY.replace("trials = 2", "trials = 10000000000000"))
    with pytest.raises(UserError, match="jobs need about"):
        load_study(source)


def test_workers_beyond_the_cores_are_capped_and_said(tmp_path, capsys):
    from omopso_rl.core.machine import usable_cores

    code, _, err = cli(capsys, "run", "--workers", "2000", "--out", tmp_path / "r", *TINY_RUN)
    assert code == 0
    assert f"--workers 2000 capped to {usable_cores()}" in err
    assert json.loads((tmp_path / "r" / "config.json").read_text())["workers"] == usable_cores()


def test_study_workers_are_capped_to_cores_jobs_and_memory(tmp_path, capsys, monkeypatch):
    from omopso_rl.core import machine

    study = load_study(write_study(tmp_path), {"workers": 2000})
    execution = Execution(study.executor, study.workers, study.address)
    per_job = study_module.job_memory(study)
    assert execution.workers_for(3, lambda: per_job) == min(machine.usable_cores(), 3)
    assert "capped" in capsys.readouterr().err
    monkeypatch.setattr(machine, "usable_cores", lambda: 64)
    monkeypatch.setattr(machine, "available_memory", lambda: 5 * per_job + 1)
    assert execution.workers_for(100, lambda: per_job) == 5
    assert "as fit in memory" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# (13) the library's evaluation workers


def test_evaluate_policies_uses_all_cores_by_default(monkeypatch):
    import omopso_rl.evaluation as evaluation
    from omopso_rl import evaluate_policies
    from omopso_rl.core.machine import usable_cores

    seen = []
    real = evaluation.evaluate

    def spy(settings, weights, seed):
        seen.append(settings.workers)
        return real(settings, weights, seed)

    monkeypatch.setattr(evaluation, "evaluate", spy)
    weights = np.random.default_rng(0).uniform(-1, 1, (3, 86))  # 4-4-4 policies of swimmer
    default = evaluate_policies("mo-swimmer-v5", weights, episodes=2, max_episode_steps=30)
    one = evaluate_policies("mo-swimmer-v5", weights, episodes=2, max_episode_steps=30, workers=1)
    assert seen == [usable_cores(), 1]
    np.testing.assert_array_equal(default, one)


# --------------------------------------------------------------------------------------------
# --help


def test_help_shows_defaults_and_names(capsys):
    from omopso_rl.algorithms.registry import ALGORITHMS
    from omopso_rl.core.policies import ACTIVATIONS

    code, out, _ = cli(capsys, "run", "--help")
    assert code == 0
    text = " ".join(out.split())
    for fragment in (
        "(default: 20)",
        "(default: 100)",
        "(default: 5)",
        "(default: 4,4,4)",
        "(default: -1,1)",
        "(default: mo-swimmer-v5; omopso-rl envs lists them)",
        f"one of {', '.join(ALGORITHMS)} (default: omopso)",
        f"{', '.join(ACTIVATIONS)} (default: tanh)",
    ):
        assert fragment in text, fragment
    code, out, _ = cli(capsys, "envs")
    assert code == 0 and "mo-swimmer-v5 *" in out.splitlines()
