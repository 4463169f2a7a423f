import os
import sys

import pytest

# The helpers at the top of tests/ (stub_env, cli_checks, ...), and every layer's folder, so that
# a test module can import another's helpers (test_report's synthetic study, say).
HERE = os.path.dirname(__file__)
sys.path.insert(0, HERE)
for _name in sorted(os.listdir(HERE)):
    _folder = os.path.join(HERE, _name)
    if os.path.isdir(_folder) and not _name.startswith((".", "_")) and _name != "without_morl":
        sys.path.append(_folder)

import stub_env  # noqa: E402

stub_env.register()


@pytest.fixture(autouse=True)
def _quiet_matplotlib(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
