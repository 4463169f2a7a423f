"""Each file of a run folder damaged in turn (truncated, wrong encoding, wrong header): the
message names the folder and the file, in one line, in every command that reads it; and run
folders that are symbolic links count in every command alike."""

from __future__ import annotations

import json
import os
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor

from omopso_rl.core.errors import UserError
from omopso_rl.run.folder import find_runs, load_run, write_run
from omopso_rl.run.runner import RunSpec, draw_front
from omopso_rl.run.runner import run as run_spec


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A run on the stub environment with every file a run folder can hold."""
    root = tmp_path_factory.mktemp("fuzz-runfolder")
    spec = RunSpec(
        "stub-continuous-v0",
        "nsga2",
        pop_size=4,
        generations=2,
        episodes=1,
        held_out_episodes=2,
        workers=1,
    )
    return write_run(root / "run", run_spec(spec), figure=draw_front)


def _truncated(data: bytes, name: str) -> bytes:
    """The file cut short: a CSV in its last row (after its first value), any other file at
    half its bytes."""
    if name.endswith(".csv"):
        head, _, last = data.rstrip(b"\n").rpartition(b"\n")
        return head + b"\n" + last.split(b",")[0] + b","
    return data[: len(data) // 2]


def _latin1(data: bytes, name: str) -> bytes:
    """A latin-1 byte (an ``é`` saved in another encoding) in the first line."""
    at = data.index(b"\n") // 2 if b"\n" in data else len(data) // 2
    return data[:at] + b"\xe9" + data[at:]


def _bom(data: bytes, name: str) -> bytes:
    return b"\xef\xbb\xbf" + data


def _utf16(data: bytes, name: str) -> bytes:
    return data.decode("utf-8").encode("utf-16")


def _header(data: bytes, name: str) -> bytes:
    """Another first line: a CSV with a column renamed, config.json a list, an archive's
    first bytes (its zip header) overwritten."""
    if name.endswith(".csv"):
        header, _, body = data.partition(b"\n")
        cells = header.split(b",")
        cells[-1] = b"renamed"
        return b",".join(cells) + b"\n" + body
    if name == "config.json":
        return b"[" + data + b"]"
    return b"NOTZIP" + data[6:]


DAMAGES = {
    "truncated": _truncated,
    "latin-1": _latin1,
    "byte-order mark": _bom,
    "UTF-16": _utf16,
    "wrong header": _header,
}
READ_FILES = (
    "config.json",
    "front.csv",
    "policies.npz",
    "history.csv",
    "history_fronts.csv",
    "held_out.csv",
    "held_out_discounted.csv",
)
# the text files whose encoding can be wrong (policies.npz is binary: its damages are the
# truncation and the header)
ENCODINGS = ("latin-1", "byte-order mark", "UTF-16")


def cases():
    for name in READ_FILES:
        for damage in DAMAGES:
            if name == "policies.npz" and damage in ENCODINGS:
                continue
            yield name, damage


def test_every_file_of_a_run_folder_is_fuzzed(run_folder):
    """The cases cover every file a run writes (front.png is a picture and diagnostics.csv a
    record for the reader, neither read back)."""
    assert {p.name for p in run_folder.iterdir()} == {*READ_FILES, "front.png", "diagnostics.csv"}


@pytest.mark.parametrize("name, damage", list(cases()))
def test_a_damaged_file_is_named_in_one_line(run_folder, tmp_path, capsys, name, damage):
    folder = shutil.copytree(run_folder, tmp_path / "run")
    path = folder / name
    path.write_bytes(DAMAGES[damage](path.read_bytes(), name))
    with pytest.raises(UserError) as error:
        load_run(folder)
    message = str(error.value)
    assert "\n" not in message
    assert str(folder) in message and name in message, message
    assert "pickle" not in message.lower()
    if damage == "wrong header" and name in (
        "history.csv",
        "history_fronts.csv",
        "held_out.csv",
        "held_out_discounted.csv",
    ):
        assert "expected" in message and "renamed" in message, message
    if damage == "byte-order mark":
        assert "byte-order mark" in message, message
    for argv in (
        ["evaluate", folder, "--episodes", "1", "--workers", "1"],
        ["render", folder, "--out", tmp_path / "videos", "--quiet"],
    ):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        one_line(err, str(folder), name)
    code, out, err = cli(
        capsys, "held-out", folder, "--held-out-episodes", "3", "--force", "--quiet"
    )
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("omopso-rl: error:")]
    assert len(errors) == 1 and name in errors[0], err
    assert not (tmp_path / "videos").exists()


@pytest.mark.parametrize("name", ["front.png", "diagnostics.csv"])
def test_a_damaged_picture_or_diagnostics_file_is_not_read(run_folder, tmp_path, name):
    folder = shutil.copytree(run_folder, tmp_path / "run")
    (folder / name).write_bytes(b"\x89PNG truncated\xff")
    assert load_run(folder).env_id == "stub-continuous-v0"
    (folder / name).unlink()  # and a folder written before it existed loads as well
    assert load_run(folder).env_id == "stub-continuous-v0"


# --------------------------------------------------------------------------------------------
# The report of a study with one damaged run: skipped, with one warning naming the file


STUDY = """
[study]
name = "links"
seed = 5
environments = ["zdt1"]
algorithms = ["nsga2", "spea2"]
trials = 2

[run]
pop_size = 4
generations = 1
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from omopso_rl.study import load_study, run_study

    root = tmp_path_factory.mktemp("links")
    source = root / "study.toml"
    source.write_text(textwrap.dedent(STUDY))
    run_study(load_study(source), root / "study", quiet=True, executor=SerialExecutor())
    return root / "study", source


TRIAL = Path("runs") / "zdt1" / "spea2" / "trial_01"


# a test problem's run (the study's) has no held_out.csv nor held_out_discounted.csv
@pytest.mark.parametrize("name, damage", [c for c in cases() if not c[0].startswith("held_out")])
def test_the_report_names_the_damaged_file_of_the_run_it_skips(study, tmp_path, name, damage):
    from omopso_rl.report.loading import load_results

    root = shutil.copytree(study[0], tmp_path / "study")
    path = root / TRIAL / name
    path.write_bytes(DAMAGES[damage](path.read_bytes(), name))
    warnings: list[str] = []
    runs, skipped = load_results(root, warn=warnings.append)
    assert len(runs) == 3 and len(skipped) == 1
    assert len(warnings) == 1 and str(root / TRIAL) in warnings[0] and name in warnings[0]


def test_the_report_command_says_which_run_it_skips(study, tmp_path, capsys):
    root = shutil.copytree(study[0], tmp_path / "study")
    path = root / TRIAL / "history.csv"
    path.write_bytes(_header(path.read_bytes(), "history.csv"))
    out = tmp_path / "report"
    argv = ["--returns", "training", "--reference", "nsga2"]
    code, _, err = cli(capsys, "report", root, "--out", out, *argv)
    assert code == 0, err
    line = one_line(err, "warning", "skipping", str(root / TRIAL), "history.csv", "expected")
    assert "renamed" in line
    assert json.loads((out / "summary.json").read_text())["n_runs"] == 3


# --------------------------------------------------------------------------------------------
# (5) run folders that are symbolic links: every command counts them


def _link_trial(root: Path, tmp_path: Path) -> Path:
    """``TRIAL`` replaced by a link to a valid copy of it outside the study."""
    elsewhere = shutil.copytree(root / TRIAL, tmp_path / "elsewhere")
    shutil.rmtree(root / TRIAL)
    (root / TRIAL).symlink_to(elsewhere, target_is_directory=True)
    return elsewhere


def test_a_linked_run_folder_counts_in_every_command(study, tmp_path, capsys):
    root = shutil.copytree(study[0], tmp_path / "study", symlinks=True)
    _link_trial(root, tmp_path)
    assert len(find_runs(root)) == 4
    code, out, err = cli(capsys, "study", study[1], "--out", root, "--quiet")
    assert code == 0, err
    assert "complete: 4 runs" in out
    report = tmp_path / "report"
    argv = ["--returns", "training", "--reference", "nsga2"]
    code, _, err = cli(capsys, "report", root, "--out", report, *argv)
    assert code == 0, err
    assert err == ""  # nothing skipped
    summary = json.loads((report / "summary.json").read_text())
    assert summary["n_runs"] == 4
    code, out, err = cli(capsys, "held-out", root, "--held-out-episodes", "2", "--quiet")
    assert code == 0, err
    assert "4 on test problems" in out


def test_a_link_that_leads_nowhere_is_said(study, tmp_path, capsys):
    root = shutil.copytree(study[0], tmp_path / "study", symlinks=True)
    shutil.rmtree(root / TRIAL)
    (root / TRIAL).symlink_to(tmp_path / "gone", target_is_directory=True)
    report = tmp_path / "report"
    argv = ["--returns", "training", "--reference", "nsga2"]
    code, _, err = cli(capsys, "report", root, "--out", report, *argv)
    assert code == 0, err
    one_line(err, "warning", "skipping", str(root / TRIAL), "does not exist")
    assert json.loads((report / "summary.json").read_text())["n_runs"] == 3


def test_a_link_back_up_is_not_followed_forever(study, tmp_path, capsys):
    root = shutil.copytree(study[0], tmp_path / "study", symlinks=True)
    (root / "runs" / "zdt1" / "loop").symlink_to(root, target_is_directory=True)
    assert len(find_runs(root)) == 4
    from omopso_rl.report.loading import load_results

    runs, skipped = load_results(root, warn=lambda message: None)
    assert len(runs) == 4 and not skipped


def test_a_run_linked_twice_is_said_once_skipped(study, tmp_path):
    from omopso_rl.report.loading import load_results

    root = shutil.copytree(study[0], tmp_path / "study", symlinks=True)
    twin = root / "runs" / "zdt1" / "spea2" / "twin"
    twin.symlink_to(root / TRIAL, target_is_directory=True)
    warnings: list[str] = []
    runs, skipped = load_results(root, warn=warnings.append)
    assert len(runs) == 4 and len(skipped) == 1
    assert "same env, algorithm and trial" in warnings[0]


def test_a_linked_run_folder_is_read_by_evaluate_and_held_out(run_folder, tmp_path, capsys):
    link = tmp_path / "link"
    copy = shutil.copytree(run_folder, tmp_path / "copy")
    link.symlink_to(copy, target_is_directory=True)
    code, _, err = cli(capsys, "evaluate", link, "--episodes", "1", "--workers", "1")
    assert code == 0, err
    code, out, err = cli(capsys, "held-out", link, "--held-out-episodes", "3", "--force", "--quiet")
    assert code == 0, err
    assert "1 run(s) added" in out
    assert load_run(copy).config["held_out"]["episodes"] == 3
    assert np.all(np.isfinite(load_run(copy).held_out))
    assert os.path.islink(link)


@pytest.mark.parametrize("identity", [1.5, [], "x", None, {"algorithms": "nsga2"}])
def test_a_study_identity_of_another_type_leaves_the_order_alone(study, tmp_path, identity):
    from omopso_rl.report.loading import load_results, study_order

    root = shutil.copytree(study[0], tmp_path / "study")
    stored = json.loads((root / "study.json").read_text())
    stored["identity"] = identity
    (root / "study.json").write_text(json.dumps(stored))
    assert study_order(root) is None
    runs, _ = load_results(root, warn=lambda message: None)
    assert len(runs) == 4
