import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

import stub_env  # noqa: E402

stub_env.register()


@pytest.fixture(autouse=True)
def _quiet_matplotlib(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
