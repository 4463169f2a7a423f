"""The report's page in a real headless Chromium (benchmarks/report_browser_check.py): at
1400 px and at a phone's 390 px, with WebGL on and off, no sideways scroll, nothing cut off,
every interactive front drawn, no console error and no network request.

Slow (a browser starts for each of the four cases); skipped, with the reason, where Chromium,
chromedriver or selenium is missing.
"""

import importlib.util
from pathlib import Path

import pytest
from test_report import ENVIRONMENTS, RADIUS, TRIALS, write_synthetic_run

from omopso_rl.report import build_report

_SPEC = importlib.util.spec_from_file_location(
    "report_browser_check",
    Path(__file__).resolve().parents[2] / "benchmarks" / "report_browser_check.py",
)
check = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(check)

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(check.missing_reason() is not None, reason=str(check.missing_reason())),
]


@pytest.mark.slow
def test_the_page_reads_on_a_desktop_and_a_phone_with_and_without_webgl(tmp_path):
    # a 2-objective and a 3-objective environment (a scatter and a linked matrix of panels)
    root = tmp_path / "study"
    for env in ENVIRONMENTS:
        for algorithm in RADIUS:
            for trial in range(TRIALS):
                write_synthetic_run(root, env, algorithm, trial)
    out = tmp_path / "report"
    build_report(root, out, warn=lambda _: None)
    assert check.check_report(out, screenshots=True) == []
    shots = sorted(p.name for p in (out / "checks").glob("*.png"))
    assert len(shots) == 4 and all((out / "checks" / s).stat().st_size > 10_000 for s in shots)
