"""A paired study's statistics: environment × trial blocks, Friedman, Nemenyi and the reference's
Holm-corrected signed-rank tests, on synthetic results with known answers."""

import numpy as np
import pytest
from scipy import stats

from omopso_rl.analysis.summary import (
    Observation,
    block_ranks,
    critical_difference,
    rank_analysis,
    summarise,
)
from omopso_rl.analysis.trial_blocks import DESIGN, reference_tests, trial_blocks
from omopso_rl.report.tables import design_sentence, ranks_markdown

ENVS = ("env_a", "env_b")
ALGORITHMS = ("omopso", "nsga2", "spea2", "moead")


def observations(value, trials=5, envs=ENVS, algorithms=ALGORITHMS, indicators=("hv",)):
    """One observation per run, ``value(env, algorithm, trial, indicator)`` its value."""
    return [
        Observation(env, a, str(t), i, float(value(env, a, t, i)))
        for env in envs
        for a in algorithms
        for t in range(trials)
        for i in indicators
    ]


def ordered(env, algorithm, trial, indicator):
    """omopso best in every block, then nsga2, spea2, moead; trials far apart from each other
    (so that the trial, not the algorithm, dominates the spread of values)."""
    offset = 10.0 * trial + (3.0 if env == "env_b" else 0.0)
    step = {"omopso": 0.3, "nsga2": 0.2, "spea2": 0.1, "moead": 0.0}[algorithm]
    return offset + step if indicator == "hv" else offset - step  # IGD+: lower is better


def test_one_algorithm_best_in_every_block_ranks_first_and_friedman_agrees_with_scipy():
    summary = summarise(observations(ordered), paired=True, test="signed-rank")
    hv = summary["hv"]
    assert hv["design"] == DESIGN
    assert hv["n_blocks"] == len(ENVS) * 5  # environments × trials
    assert hv["blocks"][:2] == [["env_a", "0"], ["env_a", "1"]]
    assert hv["average_ranks"] == {"omopso": 1.0, "nsga2": 2.0, "spea2": 3.0, "moead": 4.0}
    # the same blocks handed to scipy
    by_algorithm = [[ordered(e, a, t, "hv") for e in ENVS for t in range(5)] for a in ALGORITHMS]
    chi2, p = stats.friedmanchisquare(*by_algorithm)
    assert hv["friedman"]["statistic"] == pytest.approx(chi2)
    assert hv["friedman"]["pvalue"] == pytest.approx(p)
    assert hv["friedman"]["pvalue"] < 1e-4
    assert hv["critical_difference"] == pytest.approx(critical_difference(4, 10))
    # the reference better in all 10 pairs of each comparison: exact p = 2 / 2^10, times 3
    # for the smallest, and Holm's step-down keeps the running maximum
    for algorithm in ALGORITHMS[1:]:
        test = hv["reference_tests"][algorithm]
        assert test["n_pairs"] == 10 and test["paired_effect"] == 1.0
        assert test["p_value"] == pytest.approx(2 / 2**10)
        assert test["p_holm"] == pytest.approx(3 * 2 / 2**10)
        assert test["direction"] == test["outcome"] == "better"
    # on the per-environment means, the unpaired design would have had 2 blocks only
    unpaired = summarise(observations(ordered))
    assert unpaired["hv"]["n_blocks"] == 2 and "design" not in unpaired["hv"]


def test_identical_algorithms_show_no_difference():
    def same(env, algorithm, trial, indicator):
        return 0.1 * trial + (0.5 if env == "env_b" else 0.0)

    hv = summarise(observations(same), paired=True, test="signed-rank")["hv"]
    assert set(hv["average_ranks"].values()) == {2.5}  # (k + 1) / 2: every block all ties
    assert hv["friedman"] == {"statistic": None, "pvalue": None}
    for test in hv["reference_tests"].values():
        assert test["p_value"] == 1.0 and test["p_holm"] == 1.0
        assert test["outcome"] == "tie" and test["direction"] == "tie"
        assert test["paired_effect"] == 0.5


def test_a_block_is_complete_or_left_out():
    rows = observations(ordered, trials=4)
    # nsga2 lacks trial 3 of env_b: that block goes, the other seven stay
    rows = [o for o in rows if not (o.env == "env_b" and o.algorithm == "nsga2" and o.trial == "3")]
    hv = summarise(rows, paired=True, test="signed-rank")["hv"]
    assert hv["n_blocks"] == 7 and ["env_b", "3"] not in hv["blocks"]
    # the signed-rank tests pair what both sides have: nsga2 7 pairs, the others 8
    assert hv["reference_tests"]["nsga2"]["n_pairs"] == 7
    assert hv["reference_tests"]["spea2"]["n_pairs"] == 8


def test_trial_blocks_are_ordered_by_trial_number_and_ranked_per_block():
    trials = {
        "env_a": {
            "omopso": {"10": 1.0, "2": 5.0},
            "nsga2": {"10": 2.0, "2": 4.0},
        }
    }
    values, blocks = trial_blocks(trials, ["omopso", "nsga2"], ["env_a"])
    assert blocks == [["env_a", "2"], ["env_a", "10"]]  # 2 before 10
    assert values.tolist() == [[5.0, 4.0], [1.0, 2.0]]
    assert block_ranks(values, True).tolist() == [[1.0, 2.0], [2.0, 1.0]]
    assert rank_analysis(values, ["omopso", "nsga2"], True)["average_ranks"] == {
        "omopso": 1.5,
        "nsga2": 1.5,
    }


def test_holm_correction_by_hand():
    # Three comparisons over 8 (environment, trial) pairs, differences chosen so that the raw
    # p-values differ: a wins all 8, b wins 7 of 8 (its loss the smallest), c wins 4 of 8.
    diffs = {
        "a": [1, 2, 3, 4, 5, 6, 7, 8],
        "b": [-1, 2, 3, 4, 5, 6, 7, 8],
        "c": [1, -2, 3, -4, 5, -6, 7, -8],
    }
    reference = {str(t): 100.0 for t in range(8)}
    trials = {
        "env_a": {
            "ref": {t: v for t, v in reference.items() if int(t) < 4},
            **{k: {str(t): 100.0 - d[t] for t in range(4)} for k, d in diffs.items()},
        },
        "env_b": {
            "ref": {t: v for t, v in reference.items() if int(t) >= 4},
            **{k: {str(t): 100.0 - d[t] for t in range(4, 8)} for k, d in diffs.items()},
        },
    }
    tests = reference_tests(trials, "ref", ["ref", "a", "b", "c"], ["env_a", "env_b"], True)
    raw = {k: stats.wilcoxon(d, method="exact").pvalue for k, d in diffs.items()}
    assert {k: t["p_value"] for k, t in tests.items()} == pytest.approx(raw)
    assert raw["a"] == pytest.approx(2 / 256) and raw["b"] == pytest.approx(4 / 256)
    # Holm: sorted a < b < c; a x 3, max(that, b x 2), max(that, c x 1), each at most 1
    p_a = 3 * raw["a"]
    p_b = max(p_a, 2 * raw["b"])
    p_c = min(1.0, max(p_b, raw["c"]))
    assert tests["a"]["p_holm"] == pytest.approx(p_a)
    assert tests["b"]["p_holm"] == pytest.approx(p_b)
    assert tests["c"]["p_holm"] == pytest.approx(p_c)
    assert tests["a"]["outcome"] == "better" and tests["b"]["outcome"] == "better"
    assert tests["c"]["outcome"] == "tie"
    # lower is better: the same differences speak for the other side
    flipped = reference_tests(trials, "ref", ["ref", "a", "b", "c"], ["env_a", "env_b"], False)
    assert flipped["a"]["outcome"] == "worse" and flipped["a"]["paired_effect"] == 0.0


def test_reference_tests_need_two_pairs_and_the_reference():
    trials = {"env_a": {"ref": {"0": 1.0}, "a": {"0": 0.0}}}
    only_one = reference_tests(trials, "ref", ["ref", "a"], ["env_a"], True)
    assert only_one["a"]["p_value"] is None and only_one["a"]["outcome"] is None
    assert reference_tests(trials, "absent", ["ref", "a"], ["env_a"], True) == {}


def test_the_pooled_ranking_of_a_paired_study_is_descriptive():
    summary = summarise(
        observations(ordered, indicators=("hv", "igd_plus")), paired=True, test="signed-rank"
    )
    overall = summary["overall"]
    assert overall["descriptive"] is True
    assert overall["friedman"] == {"statistic": None, "pvalue": None}
    assert overall["critical_difference"] is None
    assert overall["n_blocks"] == len(ENVS) * 5 * 2  # environments × trials × indicators
    assert overall["average_ranks"]["omopso"] == 1.0  # lower IGD+ is better: still first
    assert summary["igd_plus"]["average_ranks"]["omopso"] == 1.0
    # the unpaired pooled ranking keeps its test
    unpaired = summarise(observations(ordered, indicators=("hv", "igd_plus")))["overall"]
    assert "descriptive" not in unpaired and unpaired["friedman"]["statistic"] is not None


def test_the_unpaired_summary_is_the_paper_design_on_environment_means():
    rng = np.random.default_rng(3)
    table = {(e, a, t): rng.random() for e in ENVS for a in ALGORITHMS for t in range(3)}
    rows = observations(lambda e, a, t, i: table[(e, a, t)], trials=3)
    summary = summarise(rows)
    means = np.array(
        [[np.mean([table[(e, a, t)] for t in range(3)]) for a in ALGORITHMS] for e in ENVS]
    )
    expected = rank_analysis(means, list(ALGORITHMS), True)
    for key in ("average_ranks", "friedman", "critical_difference", "n_blocks"):
        assert summary["hv"][key] == pytest.approx(expected[key])
    assert summary["hv"]["blocks"] == list(ENVS)
    assert "reference_tests" not in summary["hv"] and "paired" not in summary


def test_ranks_markdown_says_the_design():
    paired = summarise(observations(ordered), paired=True, test="signed-rank")
    text = ranks_markdown(paired)
    assert text.startswith("Paired design: a block is an environment × trial (10 blocks")
    assert "| Overall (descriptive) |" in text
    assert "| NSGA-II | ↓ 0.006 (0.002, 10) |" in text  # the row worse than the reference
    unpaired = summarise(observations(ordered))
    assert ranks_markdown(unpaired).startswith("| Average rank |")  # the table as it was
    assert "Overall (descriptive)" not in ranks_markdown(unpaired)
    assert design_sentence(unpaired).startswith("Unpaired design (the paper's)")
