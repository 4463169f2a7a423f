"""Nothing lost, no traceback: each numbered case of the safety review, reproduced and checked.

Cases: (1) one process per study folder, (2) --force replaces only a command's own output,
(3) output paths checked before any work, (4) finite bounds and all-diverged runs, (5) option
values, (6) study files that are not UTF-8 and booleans as numbers, (7) hand-edited run
folders, (8) reports of mixed studies, (9) settings that cannot fit, (10) the evaluate table,
(11) stats --out, (12) a worker killed mid-job, (13) the library's evaluation workers, (14)
non-finite or non-real values in run folders; and results that cannot be written.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor

from omopso_rl import study as study_module
from omopso_rl.core.errors import UserError
from omopso_rl.jobs import execution
from omopso_rl.jobs.execution import Execution
from omopso_rl.jobs.executors import JobFailure, LocalExecutor
from omopso_rl.jobs.service import LOCK_FILE, FolderLock
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.study import load_study, run_study

TINY_RUN = ["--pop-size", "4", "--generations", "1", "--episodes", "1"]
TINY_RUN += ["--max-episode-steps", "20", "--quiet"]
TINY_STUDY = """
[study]
name = "tiny"
seed = 11
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2", "moead"]
trials = 2

[run]
pop_size = 6
generations = 3
episodes = 1
max_episode_steps = 100
"""
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    one_line(err, *fragments)


def write_study(folder: Path, text: str = TINY_STUDY, name: str = "tiny.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A real run folder (mo-swimmer-v5, a handful of evaluations)."""
    spec = RunSpec("mo-swimmer-v5", "nsga2", pop_size=4, generations=1, episodes=1)
    spec = RunSpec(**{**spec.__dict__, "max_episode_steps": 20})
    path = tmp_path_factory.mktemp("run") / "run"
    write_run(path, run_spec(spec))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny study, run serially without interruption."""
    folder = tmp_path_factory.mktemp("reference")
    source = write_study(folder)
    assert run_study(load_study(source), folder / "out", executor=SerialExecutor(), quiet=True).ok
    return folder / "out"


def same_runs(first: Path, second: Path) -> None:
    runs = sorted(p.relative_to(first) for p in (first / "runs").glob("*/*/trial_*"))
    assert len(runs) == 4
    assert runs == sorted(p.relative_to(second) for p in (second / "runs").glob("*/*/trial_*"))
    for run in runs:
        for name in ("front.csv", "history_fronts.csv"):
            assert (first / run / name).read_bytes() == (second / run / name).read_bytes(), run
        np.testing.assert_array_equal(load_run(first / run).weights, load_run(second / run).weights)


# --------------------------------------------------------------------------------------------
# (1) one process per study folder


def _start_study(source: Path, out: Path, *extra: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "omopso_rl.cli", "study", str(source), "--out", str(out)]
    return subprocess.Popen(
        [*command, *extra, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _runs(out: Path) -> list[Path]:
    return list((out / "runs").glob("*/*/trial_*")) if (out / "runs").is_dir() else []


@pytest.mark.slow
def test_a_second_study_process_is_refused_naming_the_first(tmp_path, capsys):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    first = _start_study(source, out, "--workers", "1", "--generations", "12")
    deadline = time.monotonic() + 120
    while FolderLock.holder(out / LOCK_FILE) is None:
        assert first.poll() is None, first.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    code, _, err = cli(
        capsys, "study", source, "--out", out, "--generations", "12", "--workers", "2", "--quiet"
    )
    assert first.poll() is None  # the first one was running all along
    assert_one_line_error(code, err, "in use by another omopso-rl process")
    assert f"PID {first.pid} on host {socket.gethostname()}" in err
    assert "--force" not in err
    _, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    assert len(_runs(out)) == 4 and (out / "budgets.csv").is_file()
    assert not (out / LOCK_FILE).exists()


def test_the_lock_refuses_a_second_holder_and_is_released(tmp_path):
    out = tmp_path / "out"
    with FolderLock(out):
        holder = json.loads((out / LOCK_FILE).read_text())
        assert holder["pid"] == os.getpid() and holder["host"] == socket.gethostname()
        with pytest.raises(UserError, match=f"PID {os.getpid()} on host"):
            FolderLock(out).acquire()
    assert not out.exists()  # it created the folder, nothing was started: gone again
    out.mkdir()
    (out / "keep").write_text("x")
    with FolderLock(out):
        pass
    assert sorted(p.name for p in out.iterdir()) == ["keep"]


@pytest.mark.slow
def test_a_stale_lock_is_taken_over(tmp_path, capsys, reference):
    out = tmp_path / "out"
    code = (
        "import sys, time; from omopso_rl.jobs.service import FolderLock; "
        f"FolderLock({str(out)!r}).acquire(); print('held', flush=True); time.sleep(600)"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(UserError, match=f"PID {holder.pid}"):
        FolderLock(out).acquire()
    holder.send_signal(signal.SIGKILL)  # gone without releasing: its lock file stays
    holder.wait(timeout=30)
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == holder.pid
    source = write_study(tmp_path)
    result = run_study(load_study(source), out, executor=SerialExecutor(), source=str(source))
    assert result.ok and len(result.completed) == 4
    assert f"took over the lock of PID {holder.pid}" in capsys.readouterr().err
    same_runs(reference, out)


# --------------------------------------------------------------------------------------------
# (2) --force replaces only a command's own output, (3) paths checked first, (11) stats --out


def _no_search(monkeypatch):
    """Make any search fail loudly: the checks must come before it."""

    def refuse(*args, **kwargs):
        raise AssertionError("the search started before the output was checked")

    monkeypatch.setattr("omopso_rl.run.runner.run", refuse)


def test_run_force_replaces_only_a_run_folder(tmp_path, capsys, monkeypatch, run_folder):
    data = tmp_path / "mydata"
    (data / "sub").mkdir(parents=True)
    (data / "notes.txt").write_text("x")
    plain = tmp_path / "a_plain_file"
    plain.write_text("mine")
    _no_search(monkeypatch)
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
    _no_search(monkeypatch)
    monkeypatch.setattr("omopso_rl.evaluation.evaluate", _no_search)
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
        _no_search(monkeypatch)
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
    assert len(_runs(out)) == 1  # the first run, whole; the second nowhere, not even partly
    assert not list(out.rglob("*.partial-*")) and not (out / LOCK_FILE).exists()
    load_run(_runs(out)[0])
    assert not (out / "budgets.csv").exists()
    monkeypatch.setattr("omopso_rl.run.folder.np.savez", real_savez)
    code, _, err = cli(capsys, "study", source, "--out", out, "--quiet")
    assert code == 0, err
    same_runs(reference, out)


class _Recorder:
    """A JobsProgress stand-in that runs ``action`` after the first finished job."""

    def __init__(self, action=None, on_progress=None) -> None:
        self.action, self.on_progress = action, on_progress
        self.rows: list = []
        self.events: list = []

    def started(self, job, total):
        self.events.append(("started", job.label))

    def job_progress(self, job, row):
        self.rows.append((job.label, row["generation"]))
        if self.on_progress is not None:
            self.on_progress()

    def finished(self, job, failure=None):
        self.events.append(("finished", job.label, failure))
        if self.action is not None:
            action, self.action = self.action, None
            action()

    def lost(self, job, losses):
        self.events.append(("lost", job.label, losses))

    def note(self, text):
        self.events.append(("note", text))

    def close(self):
        pass


@pytest.mark.slow
def test_a_study_folder_removed_while_running_is_not_recreated(tmp_path):
    import shutil

    source = write_study(tmp_path)
    out = tmp_path / "out"
    progress = _Recorder(action=lambda: shutil.rmtree(out))
    with pytest.raises(UserError, match="removed or replaced while this process ran"):
        run_study(load_study(source), out, executor=SerialExecutor(), progress=progress)
    assert not _runs(out) and not (out / "study.json").exists()


@pytest.mark.skipif(IS_ROOT, reason="root writes into read-only folders")
def test_a_study_folder_made_read_only_mid_run_stops_with_one_line(tmp_path):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    runs = out / "runs" / "mo-swimmer-v5"
    progress = _Recorder(action=lambda: [p.chmod(0o555) for p in runs.iterdir()])
    try:
        with pytest.raises(UserError, match="cannot write") as caught:
            run_study(load_study(source), out, executor=SerialExecutor(), progress=progress)
        assert "\n" not in str(caught.value)
    finally:
        for p in runs.iterdir():
            p.chmod(0o755)
    assert len(_runs(out)) == 1 and not list(out.rglob("*.partial-*"))


def test_a_run_that_cannot_write_leaves_nothing(tmp_path, capsys, monkeypatch):
    def full_disk(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr("omopso_rl.run.folder.np.savez", full_disk)
    code, _, err = cli(capsys, "run", "--out", tmp_path / "run", *TINY_RUN)
    assert_one_line_error(code, err, "cannot write", "No space left on device")
    assert list(tmp_path.iterdir()) == []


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
    _no_search(monkeypatch)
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
    _no_search(monkeypatch)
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
# (12) a worker killed mid-job


def _slow(item):
    folder, value = item
    Path(folder, f"{value}.{os.getpid()}.{time.monotonic_ns()}").write_text("")
    time.sleep(1.0)
    if value == 5:
        raise ValueError("five is bad")
    return value * value


def _started(folder: Path, value: int) -> list[Path]:
    return list(folder.glob(f"{value}.*"))


@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_every_lost_job_run_again(tmp_path):
    import threading

    items = [(str(tmp_path), v) for v in range(6)]
    lost = []
    pids = {}

    def kill_the_worker_of_job_2():  # once jobs 2 and 3 run, one on each worker
        deadline = time.monotonic() + 120
        while not (_started(tmp_path, 2) and _started(tmp_path, 3)):
            if time.monotonic() > deadline:
                return
            time.sleep(0.01)
        pids["killed"] = int(_started(tmp_path, 2)[0].name.split(".")[1])
        pids["workers"] = executor.worker_pids()
        os.kill(pids["killed"], signal.SIGKILL)

    with LocalExecutor(2) as executor:
        killer = threading.Thread(target=kill_the_worker_of_job_2)
        killer.start()
        outcomes = {
            item[1]: outcome
            for item, outcome in executor.map_unordered(
                _slow, items, lost=lambda item, n: lost.append((item[1], n))
            )
        }
        killer.join()
    assert pids["killed"] in pids["workers"]
    assert {v: o for v, o in outcomes.items() if v != 5} == {v: v * v for v in range(5)}
    # a job's own exception: reported, run once, never retried
    assert isinstance(outcomes[5], JobFailure) and outcomes[5].error == "ValueError: five is bad"
    assert len(_started(tmp_path, 5)) == 1
    # the killed worker's job and the one on the surviving worker both ran again
    assert sorted(lost) == [(2, 1), (3, 1)]
    assert len(_started(tmp_path, 2)) == 2 and len(_started(tmp_path, 3)) == 2


def _kill_self(item):
    folder, value = item
    Path(folder, f"{value}.{os.getpid()}.{time.monotonic_ns()}").write_text("")
    if value == 0:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2)
    return value


@pytest.mark.slow
def test_a_job_that_kills_its_worker_every_time_fails_after_bounded_retries(tmp_path):
    items = [(str(tmp_path), v) for v in range(3)]
    with LocalExecutor(2, max_retries=2) as executor:
        outcomes = {item[1]: outcome for item, outcome in executor.map_unordered(_kill_self, items)}
    assert isinstance(outcomes[0], JobFailure) and "3 times" in outcomes[0].error
    assert len(_started(tmp_path, 0)) == 3  # once, then max_retries more
    assert outcomes[1] == 1 and outcomes[2] == 2  # the others finish, whatever ran beside it


def _square(item):
    return item * item


@pytest.mark.slow
def test_a_pool_broken_before_its_futures_say_so_is_restarted_without_a_loss(monkeypatch):
    # A worker's death marks the pool broken a moment before its futures report it, and a
    # submit() in that moment raises BrokenProcessPool. No real kill can be timed into that
    # moment, so a wrapper around the real pool refuses the third submit as such a pool would.
    from concurrent.futures.process import BrokenProcessPool

    executor = LocalExecutor(2)
    start = executor._start
    state = {"submits": 0, "pools": 0}

    class RefusingOnce:
        def __init__(self, pool):
            self.pool = pool

        def submit(self, *args, **kwargs):
            state["submits"] += 1
            if state["submits"] == 3:
                raise BrokenProcessPool("a child process terminated abruptly")
            return self.pool.submit(*args, **kwargs)

    def start_refusing():
        state["pools"] += 1
        return RefusingOnce(start())

    monkeypatch.setattr(executor, "_start", start_refusing)
    lost = []
    try:
        outcomes = dict(executor.map_unordered(_square, range(6), lost=lambda i, n: lost.append(i)))
    finally:
        executor.close()
    assert outcomes == {i: i * i for i in range(6)}
    assert state["pools"] == 2  # the refusing pool was replaced
    assert lost == []  # the refused job never started, and the two running ones finished


@pytest.mark.slow
def test_a_study_survives_a_worker_killed_mid_job(tmp_path, reference):
    source = write_study(tmp_path)
    executor = LocalExecutor(2)
    state = {"killed": None}

    def kill_a_worker():  # on the first progress report of a running job
        if state["killed"] is None:
            state["killed"] = executor.worker_pids()[0]
            os.kill(state["killed"], signal.SIGKILL)

    progress = _Recorder(on_progress=kill_a_worker)
    try:
        result = run_study(
            load_study(source), tmp_path / "out", executor=executor, progress=progress
        )
    finally:
        executor.close()
    assert state["killed"] is not None
    assert result.ok and len(result.completed) == 4
    assert any(event[0] == "lost" for event in progress.events)
    assert not (tmp_path / "out" / "failures.json").exists()
    same_runs(reference, tmp_path / "out")


@pytest.mark.slow
def test_ray_retries_a_killed_worker_but_not_a_job_error(tmp_path):
    ray = pytest.importorskip("ray")
    import threading

    from omopso_rl.jobs.executors import RayExecutor

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # tests are not installed

    def kill_first_attempt():
        deadline = time.monotonic() + 120
        while not _started(tmp_path, 1) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(int(_started(tmp_path, 1)[0].name.split(".")[1]), signal.SIGKILL)

    killer = threading.Thread(target=kill_first_attempt)
    killer.start()
    with RayExecutor(2) as executor:
        assert executor._task._default_options["retry_exceptions"] is False
        items = [(str(tmp_path), v) for v in (1, 5)]
        outcomes = {item[1]: outcome for item, outcome in executor.map_unordered(_slow, items)}
    killer.join()
    assert outcomes[1] == 1 and len(_started(tmp_path, 1)) == 2
    assert isinstance(outcomes[5], JobFailure) and len(_started(tmp_path, 5)) == 1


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
