"""What a reader of the report sees: provenance, legends, the direction of every arrow, the
decimals of every column, the winner-against-all test, phone-ready page and player.

One synthetic study (tests/report/test_report.py's: on training returns nsga2 beats omopso beats
moead in every trial), reported once with MOEA/D as the reference, so that every other row's
arrow must say "significantly better than the reference" (↑).
"""

import csv
import json
import math
import re

import numpy as np
import pytest
from test_report import ENVIRONMENTS, RADIUS, TRAINING, TRIALS, write_synthetic_run

from omopso_rl.analysis.summary import Observation, summarise
from omopso_rl.analysis.winner_tests import (
    holm,
    smallest_friedman_p,
    smallest_rank_sum_p,
    winner_tests,
)
from omopso_rl.jobs import service as jobs
from omopso_rl.report import build_report
from omopso_rl.report.index_page import _videos_html
from omopso_rl.report.interactive import clip_note, front_figure
from omopso_rl.report.legend import equal_indicator_notes

pytestmark = pytest.mark.slow  # builds reports and reads their pages

IDENTITY = {"name": "tiny", "seed": 11, "trials": TRIALS, "pop_size": 4, "generations": 2}
COMMAND = ["omopso-rl", "report", "STUDY", "--reference", "moead"]


@pytest.fixture(scope="module")
def page_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    jobs.open_folder(root, IDENTITY, "study.json", source="studies/tiny.toml")
    rows = []
    for env in ENVIRONMENTS:
        for algorithm in RADIUS:
            for trial in range(TRIALS):
                write_synthetic_run(root, env, algorithm, trial)
                rows.append([env, algorithm, trial, 30, 150, 3000 + trial, 0])
    with open(root / "budgets.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["env", "algorithm", "trial", "evaluations", "episodes", "steps", "diverged"]
        )
        writer.writerows(rows)
    out = tmp_path_factory.mktemp("report") / "report"
    build_report(
        root,
        out,
        returns="training",
        hv="reference-front",
        reference_algorithm="moead",
        warn=lambda _: None,
        command=COMMAND,
    )
    assert TRAINING == ["--returns", "training", "--hv", "reference-front"]
    return out


def table_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_provenance_block_names_the_study_its_settings_and_how_it_was_made(page_report):
    page = (page_report / "index.html").read_text()
    block = page[page.index("<section id='provenance'>") : page.index("</section>")]
    assert "<strong>tiny</strong>" in block and "studies/tiny.toml" in block
    assert "seed = 11" in block and f"trials = {TRIALS}" in block
    assert "omopso-rl report STUDY --reference moead" in block
    assert re.search(r"made \d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", block)
    assert "numpy " in block and "python " in block
    assert "<a href='budgets.csv'>budgets.csv</a>" in block
    # one row per environment x algorithm: trials, seeds (from config.json), largest budget
    assert block.count("<td class='num'>3,003</td>") == len(ENVIRONMENTS) * len(RADIUS)
    assert block.count("<td>0, 1, 2, 3</td>") >= len(ENVIRONMENTS) * len(RADIUS)
    assert (page_report / "budgets.csv").read_text().startswith("env,algorithm,trial")
    info = json.loads((page_report / "provenance.json").read_text())
    assert info["study"]["settings"]["seed"] == 11 and info["report"]["command"].endswith("moead")
    assert "<title>omopso-rl report: tiny</title>" in page
    assert "made" not in (page_report / "summary.json").read_text()  # summary.json: no clock


def test_page_fits_a_phone_and_needs_no_webgl(page_report):
    page = (page_report / "index.html").read_text()
    assert "<meta name='viewport' content='width=device-width, initial-scale=1'>" in page
    types = re.findall(r'"mode":"markers".*?"type":"(\w+)"', page)
    assert len(types) >= 2 * len(RADIUS) and set(types) == {"scatter"}  # SVG, not WebGL
    assert '"responsive": true' in page
    plots = re.findall(r'<div id="front-[^"]+" class="plotly-graph-div" style="([^"]+)"', page)
    assert len(plots) == len(ENVIRONMENTS) and all("width:100%" in s for s in plots)


def test_arrows_say_whether_the_row_beats_the_reference(page_report):
    # MOEA/D is the reference and the worst algorithm in every trial: every other row is
    # significantly better than it (4 trials against 4, fully separated).
    rows = table_rows(page_report / "table.csv")
    for row in rows:
        assert row["reference"] == "moead"
        if row["algorithm"] == "moead":
            assert row["row_vs_reference"] == row["arrow"] == ""
        else:
            assert (row["row_vs_reference"], row["arrow"]) == ("better", "↑")
            assert float(row["a12_row"]) == 1.0
            assert float(row["p_value"]) < 0.05
    markdown = (page_report / "table.md").read_text()
    body = [line for line in markdown.splitlines() if line.startswith("| ")][2:]
    for line in body:
        if "MOEA/D" in line:
            assert "MOEA/D (reference)" in line and not any(a in line for a in "↑↓↔")
        else:
            assert line.count("↑") == 3 and "↓" not in line
    latex = (page_report / "table.tex").read_text()
    assert latex.count("$\\uparrow$") == 3 * 2 * len(ENVIRONMENTS)
    assert "$\\downarrow$" not in latex and "MOEA/D (reference)" in latex


def test_table_files_carry_their_legend_and_the_reference(page_report):
    markdown = (page_report / "table.md").read_text()
    latex = (page_report / "table.tex").read_text()
    for text in (markdown, latex):
        assert "the reference, MOEA/D (reference)" in text
        assert "significantly better than MOEA/D" in text
        assert "Holm-corrected" in text and "Bold: best" in text
    assert "↑ significantly better than MOEA/D, ↓ significantly worse, ↔ no significant" in markdown
    assert "up arrow significantly better than MOEA/D, down arrow" in latex
    assert all(line.startswith("%") for line in latex.splitlines() if "up arrow" in line)


def test_every_column_follows_one_decimals_rule(page_report):
    page = (page_report / "index.html").read_text()
    table = page[page.index("Table 1. Final indicators") : page.index("Figure 3.")]
    table = table[table.index("<table>") : table.index("</table>")]
    cells = re.findall(r"<td class=\"num[^\"]*\"[^>]*>([^<]*)</td>", table)
    assert len(cells) == 3 * len(ENVIRONMENTS) * len(RADIUS)
    hv = cells[0::3]
    assert all(re.fullmatch(r"\d\.\d{4} ± \d\.\d{4}.*", c) for c in hv)  # HV: 4 decimals
    for k in (1, 2):  # IGD+, GD+: one count of decimals per environment, mean and std alike
        column = cells[k::3]
        for block in range(len(ENVIRONMENTS)):
            values = column[block * len(RADIUS) : (block + 1) * len(RADIUS)]
            decimals = {len(v.split(".")[1]) for c in values for v in re.findall(r"\d+\.\d+", c)}
            assert len(decimals) == 1, values
    ranks = page[page.index("Figure 3.") :]
    ranks = ranks[ranks.index("<table>") : ranks.index("</table>")]
    lines = dict(re.findall(r"<th>([^<]+)</th>((?:<td class='num'>[^<]*</td>)+)", ranks))
    chi2 = re.findall(r">([^<]*)</td>", lines["Friedman χ²"])
    assert chi2 and all(re.fullmatch(r"\d+\.\d\d", v) for v in chi2)
    p_values = re.findall(r">([^<]*)</td>", lines["Friedman p-value"])
    assert all(re.fullmatch(r"(0\.\d{3}|< 0\.001|1\.000)", v) for v in p_values)
    cd = re.findall(r">([^<]*)</td>", lines["Nemenyi CD"])
    assert all(re.fullmatch(r"\d\.\d\d", v) for v in cd)
    assert "e-" not in ranks
    for row in (page_report / "ranks.md").read_text().splitlines():
        if row.startswith("| Friedman χ²") or row.startswith("| Nemenyi CD"):
            assert all(re.fullmatch(r" \d+\.\d\d ", v) for v in row.split("|")[2:-1])


def test_the_page_shows_every_test_and_says_what_cannot_be_significant(page_report):
    page = (page_report / "index.html").read_text()
    assert "Every test behind the arrows" in page  # visible without hovering
    assert page.count("<td>best</td>") + page.count("<td>best †</td>") == 3 * len(ENVIRONMENTS)
    # 4 trials against 4: p >= 2/70 = 0.029 per test, Holm over 2 tests: 0.057 > 0.05
    assert "no winner can beat all the others" in page
    # 2 environments, 3 algorithms: the Friedman test's smallest p is chi2.sf(4, 2) = 0.135
    assert "cannot reach p &lt; 0.05 (the smallest possible p is 0.135)" in page
    assert "td.second { font-style: italic; }" in page and "tr class='reference'" in page


def test_holm_by_hand_and_against_statsmodels():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # 2 x 0.5, capped at 1
    p = np.random.default_rng(0).random(7) / 10
    multitest = pytest.importorskip("statsmodels.stats.multitest")
    expected = multitest.multipletests(p, method="holm")[1]
    assert holm(p) == pytest.approx(expected.tolist())


def test_winner_beats_all_only_when_every_corrected_test_says_so():
    rng = np.random.default_rng(1)
    samples = {
        "omopso": 0.9 + 0.01 * rng.random(5),
        "nsga2": 0.5 + 0.01 * rng.random(5),
        "moead": 0.1 + 0.01 * rng.random(5),
    }
    means = {a: float(v.mean()) for a, v in samples.items()}
    result = winner_tests(samples, means, True, 0.05)
    assert result["winner"] == "omopso" and result["beats_all"]
    p = 2 / math.comb(10, 5)
    assert [t["p_holm"] for t in result["tests"].values()] == pytest.approx([2 * p, 2 * p])
    samples["nsga2"] = samples["omopso"] - 0.001  # too close: not significantly worse
    result = winner_tests(samples, {a: float(v.mean()) for a, v in samples.items()}, True, 0.05)
    assert not result["beats_all"] and result["tests"]["nsga2"]["outcome"] == "tie"
    assert smallest_rank_sum_p(3, 3) == pytest.approx(0.1)
    assert smallest_friedman_p(2, 5) == pytest.approx(0.0916, abs=1e-4)


def test_summary_marks_the_winner_that_beats_all_in_the_tables():
    observations = [
        Observation("env_a", a, str(t), "hv", v + 0.01 * t)
        for t in range(5)
        for a, v in (("omopso", 0.9), ("nsga2", 0.5), ("moead", 0.1))
    ]
    summary = summarise(observations, reference="nsga2")
    assert summary["hv"]["winners"]["env_a"] == {"winner": "omopso", "beats_all": True}
    cells = summary["hv"]["cells"]["env_a"]
    assert cells["omopso"]["arrow"] == "↑" and cells["moead"]["arrow"] == "↓"
    assert cells["moead"]["vs_winner"] == "worse" and cells["omopso"]["vs_winner"] is None
    from omopso_rl.report.tables import table_markdown

    row = next(line for line in table_markdown(summary).splitlines() if "| OMOPSO-RL |" in line)
    assert "**0.9200 ± 0.0158** ↑ †" in row


def test_equal_igd_and_gd_plus_are_explained():
    observations = [
        Observation("mo-humanoid-v5", a, str(t), i, v + t)
        for t in range(3)
        for a, v in (("omopso", 10.0), ("nsga2", 20.0))
        for i in ("igd_plus", "gd_plus")
    ]
    summary = summarise(observations)
    summary["reference_fronts"] = {"mo-humanoid-v5": {"size": 1}}
    (note,) = equal_indicator_notes(summary)
    assert "On mo-humanoid-v5 IGD+ equals GD+" in note and "holds 1 point" in note
    observations[0] = Observation("mo-humanoid-v5", "omopso", "0", "igd_plus", 9.0)
    assert equal_indicator_notes(summarise(observations)) == []


def test_three_objectives_are_linked_svg_panels():
    reference = np.array([[3.0, 1.0, 1.0], [1.0, 3.0, 1.0], [1.0, 1.0, 3.0]])
    fronts = {"omopso": ("0", reference * 0.9), "nsga2": ("1", reference * 0.8)}
    figure = front_figure("t", fronts, reference, ["a", "b", "c"])
    assert {t.type for t in figure.data} == {"scatter"}
    assert len(figure.data) == 3 * 3  # reference + 2 algorithms, in each of the 3 panels
    shown = [t.name for t in figure.data if t.showlegend]
    assert shown == ["reference front", "OMOPSO-RL", "NSGA-II"]
    assert figure.layout.width is None


def test_video_table_plays_in_the_page_and_explains_short_clips():
    summary = {
        "reference_fronts": {
            "mo-hopper-v5": {"objective_names": ["speed", "height"], "returns_decimals": [2, 3]}
        },
        "videos": {
            "mo-hopper-v5": {
                "omopso": {
                    "trial": "1",
                    "index": "videos/x/index.json",
                    "videos": {
                        "4": {
                            "file": "videos/x/policy_4.mp4",
                            "roles": ["knee"],
                            "returns": [12.3456, 0.5],
                            "steps": 30,
                            "seconds": 0.24,
                        }
                    },
                }
            }
        },
    }
    text = _videos_html("mo-hopper-v5", summary)
    assert "<td class='num'>12.35</td><td class='num'>0.500</td>" in text
    assert "<td class='num'>0.24</td>" in text and "episode ended early" in text
    assert 'onclick="return omopsoPlay(' in text and "held-out means" in text
    # a clip cut by the study's episode cap says so, not that the body fell
    capped = clip_note({"seconds": 0.36, "steps": [40], "max_episode_steps": 40})
    assert capped.startswith("0.36 s clip of 40 steps") and "episode cap of 40 steps" in capped
    assert "fell" in clip_note({"seconds": 0.24, "steps": [30], "max_episode_steps": 1000})
