"""A study from Python, its report, and the hypervolume of each run at one reference point.

    python examples/study_and_report.py [OUT]

The study's processes start by importing this file again, so the work stays under
``if __name__ == "__main__"``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import omopso_rl

STUDY = Path(__file__).resolve().parents[1] / "studies" / "tiny.toml"


def main(out: Path) -> dict:
    result = omopso_rl.run_study(STUDY, out / "tiny", generations=2, trials=1)
    print(f"{len(result.completed)} runs, {len(result.failures)} failures")
    numbers = omopso_rl.write_report(out / "tiny", out / "tiny-report")
    print("report:", out / "tiny-report" / "index.html")
    hv = {}
    for folder in sorted((out / "tiny" / "runs" / "mo-swimmer-v5").glob("*/trial_00")):
        run = omopso_rl.load_run(folder)
        hv[run.algorithm] = omopso_rl.hypervolume_at(run.held_out, reference_point=[-10.0, -10.0])
        print(f"{run.algorithm}: held-out HV at (-10, -10) = {hv[run.algorithm]:.3f}")
    return {"result": result, "numbers": numbers, "hv": hv}


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as folder:
        main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(folder))
