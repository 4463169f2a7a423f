"""Calling the command in the test's process, and checking that a mistake is one line."""

from __future__ import annotations

from omopso_rl.cli import main


def cli(capsys, *args) -> tuple[int, str, str]:
    """``omopso-rl ARGS`` in this process: exit code, stdout, stderr."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exit_:  # argparse
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line(err: str, *fragments: str) -> str:
    """The one line of ``err`` (no traceback), which holds every fragment."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]
