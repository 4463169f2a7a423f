"""`make docs`: the API reference of the public names builds offline with no warning."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import omopso_rl

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow  # imports the package in a fresh interpreter and renders it


def test_the_makefile_builds_what_this_test_builds():
    makefile = (ROOT / "Makefile").read_text()
    assert "pdoc omopso_rl '!omopso_rl\\..*' --docformat markdown --no-search" in makefile
    assert "PYTHONWARNINGS=error" in makefile


def test_the_api_reference_builds_without_warnings(tmp_path):
    env = {**os.environ, "PDOC_ALLOW_EXEC": "1", "PYTHONWARNINGS": "error"}
    command = [sys.executable, "-m", "pdoc", "omopso_rl", r"!omopso_rl\..*"]
    command += ["--docformat", "markdown", "--no-search", "--output-directory", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    assert "warn" not in result.stderr.lower(), result.stderr
    page = (tmp_path / "omopso_rl.html").read_text()
    for name in omopso_rl.__all__:
        if name != "__version__":
            assert re.search(rf'id="{name}"', page), name
