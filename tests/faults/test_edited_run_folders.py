"""Run folders edited or damaged by hand, the evaluate table, reports of mixed studies,
and non-finite or non-real values in run folders.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli
from safety_setup import (
    TINY_STUDY,
    assert_one_line_error,
    write_study,
)
from serial_executor import SerialExecutor

from omopso_rl.core.errors import UserError
from omopso_rl.run.folder import load_run
from omopso_rl.study import load_study, run_study

# --------------------------------------------------------------------------------------------
# (7) hand-edited run folders, (10) the evaluate table


def _edited_copy(run_folder: Path, tmp_path: Path, **changes) -> Path:
    copy = tmp_path / "edited"
    copy.mkdir()
    for child in run_folder.iterdir():
        (copy / child.name).write_bytes(child.read_bytes())
    config = json.loads((copy / "config.json").read_text())
    config.update(changes)
    (copy / "config.json").write_text(json.dumps(config))
    return copy


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"gamma": "x"}, "gamma must be a number in [0, 1]"),
        ({"max_episode_steps": "abc"}, "max_episode_steps must be an integer, got 'abc'"),
        ({"env_id": "mo-swimmer-v4"}, "config.json names env_id 'mo-swimmer-v4', policies.npz"),
        ({"hidden": [3, 3]}, "config.json names hidden"),
        ({"seed": -1}, "seed must be at least 0, got -1"),
    ],
)
def test_evaluate_checks_a_hand_edited_config(tmp_path, capsys, run_folder, changes, fragment):
    edited = _edited_copy(run_folder, tmp_path, **changes)
    code, _, err = cli(capsys, "evaluate", edited, "--episodes", "1")
    assert_one_line_error(code, err, "corrupt run folder", fragment)


def test_evaluate_columns_never_run_together(capsys):
    from omopso_rl.commands.evaluate import table

    text = table(
        ["policy", "forward", "energy"],
        [["0", "-1000000.000", "-1000000.000"], ["1", "1.0", "2.5"]],
    )
    lines = text.splitlines()
    assert [line.split() for line in lines] == [
        ["policy", "forward", "energy"],
        ["0", "-1000000.000", "-1000000.000"],
        ["1", "1.0", "2.5"],
    ]
    assert len({len(line) for line in lines}) == 1


# --------------------------------------------------------------------------------------------
# (8) reports of mixed studies


@pytest.mark.slow
def test_report_refuses_runs_of_different_settings(tmp_path, capsys):
    from test_report import write_synthetic_run

    for generations, folder in ((2, "a"), (3, "b")):
        for algorithm in ("omopso", "nsga2"):
            path = write_synthetic_run(tmp_path / folder, "mo-swimmer-v5", algorithm, 0)
            config = json.loads((path / "config.json").read_text())
            config["generations"] = generations
            (path / "config.json").write_text(json.dumps(config))
    code, _, err = cli(capsys, "report", tmp_path, "--out", tmp_path / "report")
    assert_one_line_error(code, err, "differ in generations: 2 in", "3 in")
    assert not (tmp_path / "report").exists()
    # one setting: fine
    assert cli(capsys, "report", tmp_path / "a", "--out", tmp_path / "report")[0] == 0


def test_report_refuses_study_folders_of_different_settings(tmp_path, capsys):
    from test_report import write_synthetic_run

    for trials, folder in ((2, "a"), (3, "b")):
        for algorithm in ("omopso", "nsga2"):
            write_synthetic_run(tmp_path / folder, "mo-swimmer-v5", algorithm, 0)
        identity = {"name": "s", "trials": trials}
        (tmp_path / folder / "study.json").write_text(json.dumps({"identity": identity}))
    code, _, err = cli(capsys, "report", tmp_path, "--out", tmp_path / "report")
    assert_one_line_error(code, err, "holds studies with different settings (trials: 2 in")


# --------------------------------------------------------------------------------------------
# (14) non-finite or non-real values in run folders


def _damaged_copy(run_folder: Path, tmp_path: Path, damage) -> Path:
    copy = tmp_path / "damaged"
    copy.mkdir()
    for child in run_folder.iterdir():
        (copy / child.name).write_bytes(child.read_bytes())
    damage(copy)
    return copy


def _set_weights(folder: Path, change) -> None:
    with np.load(folder / "policies.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["weights"] = change(arrays["weights"])
    np.savez(folder / "policies.npz", **arrays)


def _weight(value):
    def change(weights):
        weights = weights.copy()
        weights[-1, 2] = value
        return weights

    return lambda folder: _set_weights(folder, change)


def _csv_value(name: str, value: str, line: int = 1, column: int = 0):
    """Replace one value of ``name`` (``line`` counted from the first row after the header)."""

    def damage(folder: Path) -> None:
        rows = (folder / name).read_text().splitlines()
        cells = rows[line].split(",")
        cells[column] = value
        rows[line] = ",".join(cells)
        (folder / name).write_text("\n".join(rows) + "\n")

    return damage


def _with_held_out(value: str):
    """A held-out entry and a held_out.csv (the front's values) with one value ``value``."""

    def damage(folder: Path) -> None:
        config = json.loads((folder / "config.json").read_text())
        config["held_out"] = {"episodes": 1, "seed": 5, "candidate": 0}
        (folder / "config.json").write_text(json.dumps(config))
        (folder / "held_out.csv").write_bytes((folder / "front.csv").read_bytes())
        _csv_value("held_out.csv", value, column=1)(folder)

    return damage


def _config_constant(folder: Path) -> None:
    text = (folder / "config.json").read_text()
    (folder / "config.json").write_text(text.replace('"gamma": 1.0', '"gamma": NaN'))


NON_FINITE = {
    "weights-nan": (_weight(np.nan), "policies.npz: the weights of policy"),
    "weights-inf": (_weight(np.inf), "policies.npz: the weights of policy"),
    "weights-complex": (
        lambda f: _set_weights(f, lambda w: w.astype(complex) + 1j),
        "policies.npz: weights are complex128, not real numbers",
    ),
    "weights-text": (
        lambda f: _set_weights(f, lambda w: w.astype(str)),
        "not real numbers",
    ),
    "front-nan": (_csv_value("front.csv", "nan"), "front.csv line 2 holds 'nan'"),
    "front-inf": (_csv_value("front.csv", "1e999"), "front.csv line 2 holds '1e999'"),
    "held-out-nan": (_with_held_out("nan"), "held_out.csv line 2 holds 'nan'"),
    "held-out-inf": (_with_held_out("-inf"), "held_out.csv line 2 holds '-inf'"),
    "history-fronts-nan": (
        _csv_value("history_fronts.csv", "nan", line=2, column=1),
        "history_fronts.csv line 3 holds 'nan'",
    ),
    "history-inf": (
        _csv_value("history.csv", "inf", column=5),
        "history.csv line 2 holds 'inf' (wall_time_s)",
    ),
    "config-nan": (_config_constant, "config.json holds NaN"),
}


@pytest.mark.parametrize("case", list(NON_FINITE))
def test_non_finite_values_in_a_run_folder_are_refused(tmp_path, capsys, run_folder, case):
    damage, fragment = NON_FINITE[case]
    folder = _damaged_copy(run_folder, tmp_path, damage)
    with pytest.raises(UserError, match="corrupt run folder") as caught:
        load_run(folder)
    assert fragment in str(caught.value) and "\n" not in str(caught.value)
    code, _, err = cli(capsys, "evaluate", folder, "--episodes", "1")
    assert_one_line_error(code, err, "corrupt run folder", fragment)
    before = sorted(p.name for p in folder.iterdir())
    code, _, err = cli(capsys, "held-out", folder, "--held-out-episodes", "1", "--force", "--quiet")
    assert code == 1 and "Traceback" not in err
    assert fragment in err.splitlines()[0]
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing written


@pytest.mark.slow
def test_a_non_finite_run_is_left_out_of_the_report_with_a_warning(tmp_path):
    from test_report import write_synthetic_run

    from omopso_rl.report import build_report

    for algorithm in ("omopso", "nsga2"):
        for trial in range(3):
            write_synthetic_run(tmp_path / "s", "mo-swimmer-v5", algorithm, trial)
    reference = build_report(tmp_path / "s", tmp_path / "before", warn=print)
    runs = tmp_path / "s" / "runs" / "mo-swimmer-v5"
    _csv_value("held_out.csv", "nan", line=3)(runs / "omopso" / "trial_01")
    _csv_value("history_fronts.csv", "inf", line=2, column=2)(runs / "nsga2" / "trial_02")
    warnings: list[str] = []
    summary = build_report(tmp_path / "s", tmp_path / "after", warn=warnings.append)
    assert len(warnings) == 2  # the runs in path order
    assert "nsga2/trial_02" in warnings[0] and "history_fronts.csv line 3" in warnings[0]
    assert "omopso/trial_01" in warnings[1] and "held_out.csv line 4 holds 'nan'" in warnings[1]
    assert summary["n_runs"] == reference["n_runs"] - 2 and len(summary["skipped_runs"]) == 2
    for name in ("indicators.csv", "final_indicators.csv", "table.csv"):
        text = (tmp_path / "after" / name).read_text().lower()
        assert "nan" not in text and "inf" not in text, name


@pytest.mark.slow
def test_a_study_of_a_test_problem_and_an_environment_is_reported(tmp_path, capsys):
    """docs/study.md allows environments = ["zdt1", "mo-swimmer-v5"]: each environment's runs
    are checked against each other, and a test problem's final front is its held-out set."""
    source = write_study(
        tmp_path,
        TINY_STUDY.replace('["mo-swimmer-v5"]', '["zdt1", "mo-swimmer-v5"]')
        .replace("generations = 3", "generations = 1")
        .replace("max_episode_steps = 100", "max_episode_steps = 10\nheld_out_episodes = 1"),
    )
    out = tmp_path / "out"
    assert run_study(load_study(source), out, executor=SerialExecutor(), quiet=True).ok
    for returns in ("held-out", "training"):
        report = tmp_path / f"report-{returns}"
        code, stdout, err = cli(capsys, "report", out, "--out", report, "--returns", returns)
        assert code == 0, err
        assert "report of 8 runs" in stdout
        summary = json.loads((report / "summary.json").read_text())
        assert sorted(summary["environments"]) == ["mo-swimmer-v5", "zdt1"]
    assert summary["held_out_episodes"] is None  # training returns
    held_out = json.loads((tmp_path / "report-held-out" / "summary.json").read_text())
    assert held_out["held_out_episodes"] == 1
    # the runs of one environment must still agree with each other
    config_path = out / "runs" / "zdt1" / "nsga2" / "trial_00" / "config.json"
    config = json.loads(config_path.read_text())
    config["pop_size"] = 5
    config_path.write_text(json.dumps(config))
    code, _, err = cli(capsys, "report", out, "--out", tmp_path / "r3")
    assert_one_line_error(code, err, "differ in pop_size: 6 in", "zdt1/nsga2/trial_00")
