"""The report folder is written whole or not at all, one process at a time.

A report is built beside its destination and moved into place once complete, under a lock
(docs/outputs.md): an interrupted report (Ctrl-C, a full disk) leaves the destination absent or
the old complete report, two reports into one folder never mix, a leftover of an interrupted
report never blocks the next one, and ``--videos`` without its extra is refused before any
work.
"""

from __future__ import annotations

import errno
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_checks import one_line
from test_report import write_synthetic_run

from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.jobs.locks import sibling_lock
from omopso_rl.report import build_report
from omopso_rl.run.outputs import REPORT_ENTRIES, remove_leftovers

pytestmark = pytest.mark.slow  # builds, interrupts and replaces reports

TRAINING = ["--returns", "training"]


def _study(root: Path, algorithms: tuple[str, ...]) -> Path:
    for algorithm in algorithms:
        for trial in range(2):
            write_synthetic_run(root, "mo-swimmer-v5", algorithm, trial)
    return root


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """Two small studies whose reports differ in every file."""
    root = tmp_path_factory.mktemp("studies")
    return _study(root / "a", ("omopso", "nsga2")), _study(root / "b", ("omopso", "moead"))


@pytest.fixture(scope="module")
def reports(studies, tmp_path_factory):
    """The complete report of each study, for comparison."""
    root = tmp_path_factory.mktemp("reports")
    out = []
    for k, study in enumerate(studies):
        path = root / f"r{k}"
        assert main(["report", str(study), "--out", str(path), *TRAINING]) == 0
        out.append(path)
    return out


def files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by relative path (the page and summary name their study)."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def comparable(folder: Path) -> dict[str, bytes]:
    """:func:`files` without those that name the report's own path or the time."""
    return {k: v for k, v in files(folder).items() if k.endswith((".csv", ".md", ".tex"))}


def assert_no_leftovers(parent: Path) -> None:
    left = [p.name for p in parent.iterdir() if p.name.startswith(".")]
    assert not left, left


def _fail_late(monkeypatch, error: BaseException) -> None:
    """Make the report fail after its tables, figures and CSVs are written, just before the
    page: the point where an interrupted report used to leave a half-written folder. (A
    deterministic stand-in for Ctrl-C or a full disk; the SIGINT test below does it for real.)"""

    def fail(out_dir):
        (out_dir / "plotly.min.js").write_text("/* truncated")
        raise error

    monkeypatch.setattr("omopso_rl.report.files.write_plotly_js", fail)


@pytest.mark.parametrize(
    "error",
    [KeyboardInterrupt(), OSError(errno.ENOSPC, "No space left on device")],
    ids=["interrupted", "disk-full"],
)
def test_a_failed_report_leaves_no_folder(studies, tmp_path, capsys, monkeypatch, error):
    out = tmp_path / "R"
    _fail_late(monkeypatch, error)
    code = main(["report", str(studies[0]), "--out", str(out), *TRAINING])
    err = capsys.readouterr().err
    if isinstance(error, KeyboardInterrupt):
        assert code == 130 and "interrupted" in err
    else:
        assert code == 2
        one_line(err, f"cannot write {out}: No space left on device")
    assert not out.exists()
    assert_no_leftovers(tmp_path)
    monkeypatch.undo()  # the next report is not blocked
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0


@pytest.mark.parametrize(
    "error",
    [KeyboardInterrupt(), OSError(errno.ENOSPC, "No space left on device")],
    ids=["interrupted", "disk-full"],
)
def test_a_failed_report_force_keeps_the_old_report_whole(
    studies, reports, tmp_path, capsys, monkeypatch, error
):
    out = tmp_path / "R"
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    before = files(out)
    _fail_late(monkeypatch, error)
    code = main(["report", str(studies[1]), "--out", str(out), "--force", *TRAINING])
    assert code != 0
    capsys.readouterr()
    assert files(out) == before  # the old report, every file of it
    assert_no_leftovers(tmp_path)


def _started(out: Path) -> bool:
    """Whether a report's temporary folder beside ``out`` holds a file yet."""
    for partial in out.parent.glob(f".{out.name}.partial-*"):
        try:
            if any(partial.iterdir()):
                return True
        except FileNotFoundError:  # moved into place or removed meanwhile
            pass
    return False


def test_sigint_mid_report_leaves_the_old_report_or_the_new_one(studies, reports, tmp_path):
    """A real ``report --force`` process, interrupted once it has started writing."""
    out = tmp_path / "R"
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    before = files(out)
    command = [sys.executable, "-m", "omopso_rl", "report", str(studies[1]), "--out", str(out)]
    process = subprocess.Popen([*command, "--force", *TRAINING], stderr=subprocess.PIPE, text=True)
    while process.poll() is None and not _started(out):
        time.sleep(0.005)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode in (0, 130), err
    # the old report, whole, or (the signal came as it was moved in) the new one, whole
    assert files(out) == before or comparable(out) == comparable(reports[1])
    if process.returncode == 130:
        assert "interrupted" in err
    # whatever was left beside it is cleared by the next report
    assert main(["report", str(studies[0]), "--out", str(out), "--force", *TRAINING]) == 0
    assert comparable(out) == comparable(reports[0])
    assert_no_leftovers(tmp_path)


def test_a_report_being_written_refuses_a_second_process_inone_line(studies, tmp_path, capsys):
    out = tmp_path / "R"
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    before = files(out)
    with sibling_lock(out, "report"):  # as a first `report --force` holds it while it works
        code = main(["report", str(studies[1]), "--out", str(out), "--force", *TRAINING])
        err = capsys.readouterr().err
        assert code == 2
        one_line(err, f"{out} is in use by another omopso-rl process (PID")
        assert files(out) == before
    assert not (tmp_path / ".R.lock").exists()


def test_concurrent_report_force_never_mixes_two_studies(studies, reports, tmp_path):
    """Two real ``report --force`` processes into one folder, twice: each ends in the
    report of one study (or is refused in one line), never a mixture."""
    out = tmp_path / "R"
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    expected = [comparable(r) for r in reports]
    for _ in range(2):
        processes = [
            subprocess.Popen(
                [sys.executable, "-m", "omopso_rl", "report", str(study), "--out", str(out)]
                + ["--force", *TRAINING],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            for study in studies
        ]
        for process in processes:
            _, err = process.communicate(timeout=120)
            assert process.returncode in (0, 2), err
            if process.returncode == 2:
                one_line(err, "is in use by another omopso-rl process")
        assert comparable(out) in expected
        summary = json.loads((out / "summary.json").read_text())
        assert comparable(out) == expected[[str(s) for s in studies].index(summary["results_dir"])]
        assert_no_leftovers(tmp_path)


def test_leftovers_of_a_killed_report_do_not_block_the_next(studies, reports, tmp_path, capsys):
    out = tmp_path / "R"
    # a report killed (SIGKILL, power cut) while building: its temporary folder is left
    partial = tmp_path / ".R.partial-abc123"
    partial.mkdir()
    (partial / "indicators.csv").write_text("env,alg")
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    assert comparable(out) == comparable(reports[0])
    assert_no_leftovers(tmp_path)
    # killed between moving the old report aside and the new one in: the old one comes back
    (tmp_path / "R").rename(tmp_path / ".R.replaced")
    assert remove_leftovers(out) == [tmp_path / ".R.replaced"]
    assert comparable(out) == comparable(reports[0]) and not (tmp_path / ".R.replaced").exists()


def test_a_half_written_report_of_an_older_version_is_replaced_by_force(
    studies, reports, tmp_path, capsys
):
    """What an interrupted report used to leave in place: CSVs, figures, a truncated
    plotly.min.js, no index.html. A plain report refuses it, ``--force`` replaces it."""
    out = tmp_path / "R"
    (out / "figures").mkdir(parents=True)
    (out / "indicators.csv").write_text("env,algorithm\n")
    (out / "plotly.min.js").write_text("/* trunc")
    assert {p.name for p in out.iterdir()} <= REPORT_ENTRIES
    code = main(["report", str(studies[0]), "--out", str(out), *TRAINING])
    err = capsys.readouterr().err
    assert code == 2
    one_line(err, "already exists", "pass --force to replace it")
    assert main(["report", str(studies[0]), "--out", str(out), "--force", *TRAINING]) == 0
    assert comparable(out) == comparable(reports[0])
    # a folder holding anything else is still refused, with or without --force
    (out / "notes.txt").write_text("mine")
    (out / "index.html").unlink()
    code = main(["report", str(studies[0]), "--out", str(out), "--force", *TRAINING])
    one_line(capsys.readouterr().err, "is not a report folder")
    assert (out / "notes.txt").exists()


def test_the_report_is_the_same_bytes_whatever_its_folder_was(studies, reports, tmp_path):
    """Built in a temporary folder and moved: no file names that folder."""
    out = tmp_path / "elsewhere" / "R"
    assert main(["report", str(studies[0]), "--out", str(out), *TRAINING]) == 0
    assert files(out).keys() == files(reports[0]).keys()
    for name, data in files(out).items():
        assert b".partial-" not in data, name
        if name.endswith((".csv", ".md", ".tex", ".json")) and name != "provenance.json":
            assert data == files(reports[0])[name], name  # provenance.json: when and how


def test_videos_without_imageio_ffmpeg_are_refused_before_any_work(
    studies, tmp_path, capsys, monkeypatch
):
    # None in sys.modules makes `import imageio_ffmpeg` fail as if it were not installed
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    monkeypatch.setattr(
        "omopso_rl.report.check_opengl", lambda: pytest.fail("checked after the extra")
    )
    monkeypatch.setattr(
        "omopso_rl.report.loading.load_results", lambda *a, **k: pytest.fail("work started")
    )
    out = tmp_path / "R"
    code = main(["report", str(studies[0]), "--out", str(out), "--videos"])
    err = capsys.readouterr().err
    assert code == 2
    one_line(err, "videos need imageio-ffmpeg", "pip install 'omopso-rl[render]'")
    assert not out.exists() and not list(tmp_path.iterdir())
    with pytest.raises(UserError, match="imageio-ffmpeg"):
        build_report(studies[0], out, videos=True)
