"""Outputs: --force replaces only a command's own output, output paths are checked before
any work, stats --out is never overwritten silently, and results that cannot be written
leave nothing behind.
"""

from __future__ import annotations

import errno
import json

import numpy as np
import pytest
from cli_checks import cli
from safety_setup import (
    IS_ROOT,
    TINY_RUN,
    Recorder,
    assert_one_line_error,
    no_search,
    run_folders,
    same_runs,
    write_study,
)
from serial_executor import SerialExecutor

from omopso_rl.core.errors import UserError
from omopso_rl.jobs import execution
from omopso_rl.jobs.service import LOCK_FILE
from omopso_rl.run.folder import load_run
from omopso_rl.study import load_study, run_study

# --------------------------------------------------------------------------------------------
# (2) --force replaces only a command's own output, (3) paths checked first, (11) stats --out


def test_run_force_replaces_only_a_run_folder(tmp_path, capsys, monkeypatch, run_folder):
    data = tmp_path / "mydata"
    (data / "sub").mkdir(parents=True)
    (data / "notes.txt").write_text("x")
    plain = tmp_path / "a_plain_file"
    plain.write_text("mine")
    no_search(monkeypatch)
    code, _, err = cli(capsys, "run", "--out", data, "--force", *TINY_RUN)
    assert_one_line_error(code, err, "is not a run folder", "--force replaces only a run folder")
    assert (data / "notes.txt").read_text() == "x" and (data / "sub").is_dir()
    code, _, err = cli(capsys, "run", "--out", plain, "--force", *TINY_RUN)
    assert_one_line_error(code, err, "not a folder")
    assert plain.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_plain_file", "mydata"]
    # a run folder (with a file of a user's beside its own) is not a run folder either
    copy = tmp_path / "copy"
    copy.mkdir()
    for child in run_folder.iterdir():
        (copy / child.name).write_bytes(child.read_bytes())
    (copy / "my-notes.md").write_text("keep")
    code, _, err = cli(capsys, "run", "--out", copy, "--force", *TINY_RUN)
    assert_one_line_error(code, err, "is not a run folder")
    assert (copy / "my-notes.md").is_file()


def test_forced_outputs_of_evaluate_report_and_stats_must_be_theirs(tmp_path, capsys, run_folder):
    foreign_csv = tmp_path / "mine.csv"
    foreign_csv.write_text("a,b\n1,2\n")
    code, _, err = cli(capsys, "evaluate", run_folder, "--out", foreign_csv, "--force")
    assert_one_line_error(code, err, "is not a evaluation table")
    assert foreign_csv.read_text() == "a,b\n1,2\n"
    foreign_json = tmp_path / "mine.json"
    foreign_json.write_text('{"a": 1}')
    table = tmp_path / "table.csv"
    table.write_text("env,algorithm,trial,indicator,value\ne,omopso,0,hv,1\ne,nsga2,0,hv,2\n")
    code, _, err = cli(capsys, "stats", table, "--out", foreign_json, "--force")
    assert_one_line_error(code, err, "is not a statistics file")
    assert foreign_json.read_text() == '{"a": 1}'
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "thesis.tex").write_text("x")
    code, _, err = cli(capsys, "report", run_folder.parent, "--out", folder, "--force")
    assert_one_line_error(code, err, "is not a report folder")
    assert (folder / "thesis.tex").read_text() == "x"


def test_stats_out_is_never_overwritten_silently(tmp_path, capsys):
    table = tmp_path / "table.csv"
    table.write_text("env,algorithm,trial,indicator,value\ne,omopso,0,hv,1\ne,nsga2,0,hv,2\n")
    out = tmp_path / "stats.json"
    assert cli(capsys, "stats", table, "--out", out)[0] == 0
    first = out.read_text()
    out.write_text(first.replace('"alpha": 0.05', '"alpha": 0.05 '))
    code, _, err = cli(capsys, "stats", table, "--out", out, "--alpha", "0.1")
    assert_one_line_error(code, err, "already exists", "--force")
    assert '"alpha": 0.05 ' in out.read_text()
    assert cli(capsys, "stats", table, "--out", out, "--alpha", "0.1", "--force")[0] == 0
    assert json.loads(out.read_text())["alpha"] == 0.1


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["run", "--out", "{file}/sub", *TINY_RUN], "is a file, not a folder"),
        (["run", "--out", "", *TINY_RUN], "--out is empty"),
        (["evaluate", "{run}", "--out", "{dir}", "--force"], "is a folder"),
        (["stats", "{table}", "--out", "{dir}"], "is a folder"),
        (["stats", "{table}", "--out", "{file}/x"], "is a file, not a folder"),
        (["study", "{study}", "--out", "{file}"], "is not a folder"),
        (["report", "{results}", "--out", "{file}/sub"], "is a file, not a folder"),
        (["report", "{results}", "--out", ""], "--out is empty"),
    ],
)
def test_output_path_mistakes_are_one_line_before_any_work(
    tmp_path, capsys, monkeypatch, run_folder, args, fragment
):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir").mkdir()
    (tmp_path / "table.csv").write_text("env,algorithm,trial,indicator,value\ne,a,0,hv,1\n")
    study = write_study(tmp_path)
    names = {
        "file": tmp_path / "file",
        "dir": tmp_path / "dir",
        "run": run_folder,
        "table": tmp_path / "table.csv",
        "study": study,
        "results": run_folder.parent,
    }
    before = sorted(p.name for p in tmp_path.rglob("*"))
    no_search(monkeypatch)
    monkeypatch.setattr("omopso_rl.evaluation.evaluate", no_search)
    code, _, err = cli(capsys, *[a.format(**names) for a in args])
    assert_one_line_error(code, err, fragment)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing left behind
    assert not list(run_folder.parent.glob(".*partial*"))


@pytest.mark.skipif(IS_ROOT, reason="root writes into read-only folders")
def test_an_unwritable_output_folder_is_found_before_the_search(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        no_search(monkeypatch)
        code, _, err = cli(capsys, "run", "--out", locked / "run", *TINY_RUN)
        assert_one_line_error(code, err, f"cannot write in {locked}")
    finally:
        locked.chmod(0o755)


# --------------------------------------------------------------------------------------------
# Results that cannot be written


@pytest.mark.slow
def test_a_study_that_cannot_write_a_run_stops_with_one_line_and_resumes(
    tmp_path, capsys, monkeypatch, reference
):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    real_savez = np.savez
    calls = []

    def full_disk(path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_savez(path, *args, **kwargs)

    monkeypatch.setattr("omopso_rl.run.folder.np.savez", full_disk)
    monkeypatch.setattr(execution, "make_executor", lambda *a, **k: SerialExecutor())
    code, _, err = cli(capsys, "study", source, "--out", out, "--quiet")
    assert_one_line_error(code, err, "cannot write", "No space left on device")
    assert len(run_folders(out)) == 1  # the first run, whole; the second nowhere, not even partly
    assert not list(out.rglob("*.partial-*")) and not (out / LOCK_FILE).exists()
    load_run(run_folders(out)[0])
    assert not (out / "budgets.csv").exists()
    monkeypatch.setattr("omopso_rl.run.folder.np.savez", real_savez)
    code, _, err = cli(capsys, "study", source, "--out", out, "--quiet")
    assert code == 0, err
    same_runs(reference, out)


@pytest.mark.slow
def test_a_study_folder_removed_while_running_is_not_recreated(tmp_path):
    import shutil

    source = write_study(tmp_path)
    out = tmp_path / "out"
    progress = Recorder(action=lambda: shutil.rmtree(out))
    with pytest.raises(UserError, match="removed or replaced while this process ran"):
        run_study(load_study(source), out, executor=SerialExecutor(), progress=progress)
    assert not run_folders(out) and not (out / "study.json").exists()


@pytest.mark.skipif(IS_ROOT, reason="root writes into read-only folders")
def test_a_study_folder_made_read_only_mid_run_stops_with_one_line(tmp_path):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    runs = out / "runs" / "mo-swimmer-v5"
    progress = Recorder(action=lambda: [p.chmod(0o555) for p in runs.iterdir()])
    try:
        with pytest.raises(UserError, match="cannot write") as caught:
            run_study(load_study(source), out, executor=SerialExecutor(), progress=progress)
        assert "\n" not in str(caught.value)
    finally:
        for p in runs.iterdir():
            p.chmod(0o755)
    assert len(run_folders(out)) == 1 and not list(out.rglob("*.partial-*"))


def test_a_run_that_cannot_write_leaves_nothing(tmp_path, capsys, monkeypatch):
    def full_disk(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr("omopso_rl.run.folder.np.savez", full_disk)
    code, _, err = cli(capsys, "run", "--out", tmp_path / "run", *TINY_RUN)
    assert_one_line_error(code, err, "cannot write", "No space left on device")
    assert list(tmp_path.iterdir()) == []
