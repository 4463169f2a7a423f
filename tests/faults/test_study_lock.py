"""One process per study folder: a second is refused, a stale lock is taken over."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_checks import cli
from safety_setup import (
    assert_one_line_error,
    run_folders,
    same_runs,
    write_study,
)
from serial_executor import SerialExecutor

from omopso_rl.core.errors import UserError
from omopso_rl.jobs.service import LOCK_FILE, FolderLock
from omopso_rl.study import load_study, run_study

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
    assert len(run_folders(out)) == 4 and (out / "budgets.csv").is_file()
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
