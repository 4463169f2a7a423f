"""Every result byte for byte: a small study of every population algorithm, pinned by hashes.

The hashes were recorded from the code as it stood before the package was restructured; a
change that alters any of them changes what a seed gives, which no refactoring may do. The
study runs twice, serially and on two workers, and both must give the pinned files. The
physics (MuJoCo) and our engines are bit-identical across x86-64 machines (docs/engine.md);
PGMORL is left out, since torch's float32 kernels differ between CPUs (docs/pgmorl.md: its
determinism on one machine is tested in tests/algorithms/test_pgmorl.py).
"""

from __future__ import annotations

import hashlib
import textwrap
from pathlib import Path

import pytest

from omopso_rl.cli import main

pytestmark = pytest.mark.slow  # runs a small study of every algorithm

STUDY = """
[study]
name = "identity"
seed = 99
environments = ["mo-swimmer-v5", "mo-hopper-v5"]
algorithms = ["omopso", "omopso-plus", "nsga2", "nsga3", "moead", "smsemoa"]
trials = 1

[run]
pop_size = 6
generations = 2
episodes = 1
max_episode_steps = 30
held_out_episodes = 2
"""
RUN_FILES = ("front.csv", "held_out.csv", "history.csv", "history_fronts.csv")
REPORT_FILES = ("table.csv", "table.md", "final_indicators.csv", "indicators.csv", "ranks.md")

# sha256 of each file (first 16 hex digits), recorded before the redesign. The report's five
# were recorded again when the report changed its format on purpose (arrows that speak for the
# row, legends, EUM and cardinality rows); its HV, IGD+ and GD+ rows were checked to be the
# same bytes as the old report's on the same runs. The run files' hashes never changed. The
# two files with EUM rows were pinned again when EUM became the same bits on every CPU (its
# weights shipped, its sums in a fixed order): before, they differed between an Intel Xeon
# and an AMD EPYC. final_indicators.csv was pinned again when every report gained the absolute
# HV at the declared reference point (data/reference_points.csv, the paper protocol's): its
# rows `hv_abs` are appended after the others, whose bytes were checked to be the same as
# before. Of the report's other files under the paper protocol, Table 1 (table.*), ranks.md,
# indicators.csv and summary.json's numbers are unchanged; table_utility.*, ranks_utility.md
# (Table 2 gained the column "HV at r", its overall ranks still pool EUM and cardinality),
# summary.json (new entries protocol and protocol_table), index.html (the protocol table) and
# the new protocol.csv changed or were added on purpose (none of them pinned here).
PINNED: dict[str, str] = {
    "mo-hopper-v5/moead/trial_00/front.csv": "0edb6cf392f8febb",
    "mo-hopper-v5/moead/trial_00/held_out.csv": "38e8864cd0d1aa65",
    "mo-hopper-v5/moead/trial_00/history.csv": "00587160024df704",
    "mo-hopper-v5/moead/trial_00/history_fronts.csv": "63334a93d472e3ef",
    "mo-hopper-v5/nsga2/trial_00/front.csv": "5d2407534e667704",
    "mo-hopper-v5/nsga2/trial_00/held_out.csv": "19fcb27381c102f4",
    "mo-hopper-v5/nsga2/trial_00/history.csv": "4256ea1397087903",
    "mo-hopper-v5/nsga2/trial_00/history_fronts.csv": "f0e2fee60c243cd1",
    "mo-hopper-v5/nsga3/trial_00/front.csv": "975aba2dc6eaf5f5",
    "mo-hopper-v5/nsga3/trial_00/held_out.csv": "c500e0df8765fb4d",
    "mo-hopper-v5/nsga3/trial_00/history.csv": "b8bb3428f3ddb98a",
    "mo-hopper-v5/nsga3/trial_00/history_fronts.csv": "cdf65d8d941300fa",
    "mo-hopper-v5/omopso-plus/trial_00/front.csv": "87d2e7833a3c5cf9",
    "mo-hopper-v5/omopso-plus/trial_00/held_out.csv": "2c3aae7db64b6705",
    "mo-hopper-v5/omopso-plus/trial_00/history.csv": "c7265239bb7eb331",
    "mo-hopper-v5/omopso-plus/trial_00/history_fronts.csv": "97a25841fb463746",
    "mo-hopper-v5/omopso/trial_00/front.csv": "b38011f0b1a44e1b",
    "mo-hopper-v5/omopso/trial_00/held_out.csv": "5f25edc0fbac0d05",
    "mo-hopper-v5/omopso/trial_00/history.csv": "7297146774beaaea",
    "mo-hopper-v5/omopso/trial_00/history_fronts.csv": "c1d57ba0465834c8",
    "mo-hopper-v5/smsemoa/trial_00/front.csv": "9fbd8a6159d867d7",
    "mo-hopper-v5/smsemoa/trial_00/held_out.csv": "3cb760c3272a1cec",
    "mo-hopper-v5/smsemoa/trial_00/history.csv": "fa5b6b6d634465b0",
    "mo-hopper-v5/smsemoa/trial_00/history_fronts.csv": "e63f26af8118bc43",
    "mo-swimmer-v5/moead/trial_00/front.csv": "5fe88732dd7ca029",
    "mo-swimmer-v5/moead/trial_00/held_out.csv": "f256561b71d339df",
    "mo-swimmer-v5/moead/trial_00/history.csv": "db83b253fab30555",
    "mo-swimmer-v5/moead/trial_00/history_fronts.csv": "3ac50596cb737a2e",
    "mo-swimmer-v5/nsga2/trial_00/front.csv": "4ab5457b3eb9ccdb",
    "mo-swimmer-v5/nsga2/trial_00/held_out.csv": "03a0329ebb8d088a",
    "mo-swimmer-v5/nsga2/trial_00/history.csv": "da91a5de4c7f3c84",
    "mo-swimmer-v5/nsga2/trial_00/history_fronts.csv": "bea0a8960869e52e",
    "mo-swimmer-v5/nsga3/trial_00/front.csv": "a80ddb9292054c57",
    "mo-swimmer-v5/nsga3/trial_00/held_out.csv": "515b0fea6b017248",
    "mo-swimmer-v5/nsga3/trial_00/history.csv": "d6aab0d1566b48c5",
    "mo-swimmer-v5/nsga3/trial_00/history_fronts.csv": "657f8a64db7f9171",
    "mo-swimmer-v5/omopso-plus/trial_00/front.csv": "18f6c767419cee40",
    "mo-swimmer-v5/omopso-plus/trial_00/held_out.csv": "c6e7b8765a3da367",
    "mo-swimmer-v5/omopso-plus/trial_00/history.csv": "3ecd50359b77f1e5",
    "mo-swimmer-v5/omopso-plus/trial_00/history_fronts.csv": "63975fae97c4130b",
    "mo-swimmer-v5/omopso/trial_00/front.csv": "34a9117dfd92b3d2",
    "mo-swimmer-v5/omopso/trial_00/held_out.csv": "0092de11d678109e",
    "mo-swimmer-v5/omopso/trial_00/history.csv": "1a8c563f88f81c48",
    "mo-swimmer-v5/omopso/trial_00/history_fronts.csv": "14166cba6110000f",
    "mo-swimmer-v5/smsemoa/trial_00/front.csv": "0cb08b87494125e7",
    "mo-swimmer-v5/smsemoa/trial_00/held_out.csv": "b6657670d5fd1566",
    "mo-swimmer-v5/smsemoa/trial_00/history.csv": "918f17a4ec1787fb",
    "mo-swimmer-v5/smsemoa/trial_00/history_fronts.csv": "da7cc4190c2150f4",
    "report/final_indicators.csv": "db34045fed867124",
    "report/indicators.csv": "c0fa55a094229c0b",
    "report/ranks.md": "50cf4bf06faa4084",
    "report/table.csv": "cdd400e621a497de",
    "report/table.md": "07adf06c8422bb03",
}


def digest(path: Path) -> str:
    """The file's hash; of history.csv without its wall_time_s column, which is a clock."""
    data = path.read_bytes()
    if path.name == "history.csv":
        rows = [line.split(",") for line in data.decode().splitlines()]
        clock = rows[0].index("wall_time_s")
        data = "\n".join(",".join(r[:clock] + r[clock + 1 :]) for r in rows).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def run_and_hash(tmp_path: Path, workers: int) -> dict[str, str]:
    source = tmp_path / "identity.toml"
    source.write_text(textwrap.dedent(STUDY))
    out, report = tmp_path / f"study-{workers}", tmp_path / f"report-{workers}"
    assert (
        main(["study", str(source), "--out", str(out), "--workers", str(workers), "--quiet"]) == 0
    )
    assert main(["report", str(out), "--out", str(report)]) == 0
    hashes = {}
    for folder in sorted((out / "runs").glob("*/*/trial_*")):
        name = "/".join(folder.relative_to(out / "runs").parts)
        for file in RUN_FILES:
            hashes[f"{name}/{file}"] = digest(folder / file)
    for file in REPORT_FILES:
        hashes[f"report/{file}"] = digest(report / file)
    return hashes


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> dict[str, str]:
    return run_and_hash(tmp_path_factory.mktemp("identity"), workers=1)


def test_a_seed_gives_the_pinned_files(serial):
    assert len(serial) == 2 * 6 * len(RUN_FILES) + len(REPORT_FILES)
    changed = {k: v for k, v in serial.items() if PINNED.get(k) != v}
    assert not changed, f"results changed: {sorted(changed)}"


def test_two_workers_give_the_same_files(serial, tmp_path):
    assert run_and_hash(tmp_path, workers=2) == serial


def test_a_committed_full_length_run_of_omopso_rl_reproduces(tmp_path):
    """The paper's OMOPSO-RL at full length: trial 1 of the set-up study's paper set-up on
    hopper (its collapsed run, 69,512 steps, so the cheapest), run again by its study file,
    gives the committed run folder's files byte for byte (history.csv but its clock)."""
    root = Path(__file__).resolve().parents[2]
    committed = root / "docs/setup-full-paper-study/runs/mo-hopper-v5/omopso/trial_01"
    if not committed.is_dir():
        pytest.skip("the set-up study's run folders are not here")
    study = root / "studies" / "setup-full-paper.toml"
    argv = [
        "study", str(study), "--out", str(tmp_path), "--envs", "mo-hopper-v5",
        "--algorithms", "omopso", "--trials", "2", "--shard", "1/2", "--quiet",
    ]  # fmt: skip
    assert main(argv) == 0
    rerun = tmp_path / "runs/mo-hopper-v5/omopso/trial_01"
    for name in ("front.csv", "held_out.csv", "held_out_discounted.csv", "history_fronts.csv",
                 "diagnostics.csv", "policies.npz"):  # fmt: skip
        assert (rerun / name).read_bytes() == (committed / name).read_bytes(), name

    def without_clock(path: Path) -> list[list[str]]:
        rows = [line.split(",") for line in path.read_text(encoding="utf-8").splitlines()]
        column = rows[0].index("wall_time_s")
        return [row[:column] + row[column + 1 :] for row in rows]

    assert without_clock(rerun / "history.csv") == without_clock(committed / "history.csv")
