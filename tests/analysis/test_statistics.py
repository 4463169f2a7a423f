"""Ranks, Friedman, Nemenyi, rank-sum arrows and marks against scipy and hand-made tables."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from omopso_rl.analysis.summary import (
    Observation,
    best_marks,
    block_ranks,
    critical_difference,
    friedman_from_ranks,
    nemenyi_q,
    rank_sum,
    rank_sum_test,
    read_table,
    signed_rank,
    summarise,
    vargha_delaney_a,
)
from omopso_rl.cli import main
from omopso_rl.core.errors import UserError

# q_0.05 of the Nemenyi test, Demšar (2006), Table 5(a).
DEMSAR_Q05 = {2: 1.960, 3: 2.343, 4: 2.569, 5: 2.728, 6: 2.850, 10: 3.164}


def test_block_ranks_one_is_best_and_ties_are_averaged():
    values = np.array([[0.9, 0.5, 0.5, 0.1]])
    np.testing.assert_allclose(block_ranks(values, True), [[1.0, 2.5, 2.5, 4.0]])
    np.testing.assert_allclose(block_ranks(values, False), [[4.0, 2.5, 2.5, 1.0]])
    mixed = block_ranks(np.array([[1.0, 2.0], [1.0, 2.0]]), [True, False])
    np.testing.assert_allclose(mixed, [[2.0, 1.0], [1.0, 2.0]])


@pytest.mark.parametrize("k, n_blocks, seed", [(3, 7, 0), (4, 5, 1), (5, 21, 2), (5, 2, 3)])
def test_friedman_matches_scipy_with_ties(k, n_blocks, seed):
    rng = np.random.default_rng(seed)
    values = rng.integers(0, 4, size=(n_blocks, k)).astype(float)  # many ties
    values[0] = [1.0] * k  # one block all tied
    expected = stats.friedmanchisquare(*values.T)
    statistic, pvalue = friedman_from_ranks(block_ranks(values, False))
    assert statistic == pytest.approx(expected.statistic, rel=1e-12)
    assert pvalue == pytest.approx(expected.pvalue, rel=1e-10)
    # The direction of every block does not change the statistic.
    assert friedman_from_ranks(block_ranks(values, True))[0] == pytest.approx(statistic)


def test_friedman_with_two_algorithms_by_hand():
    # One algorithm best in every one of N blocks: rank sums N and 2N, chi2 = N with 1 dof.
    values = np.array([[2.0, 1.0]] * 5)
    statistic, pvalue = friedman_from_ranks(block_ranks(values, True))
    assert statistic == pytest.approx(5.0)
    assert pvalue == pytest.approx(stats.chi2.sf(5.0, 1))


def test_friedman_undefined_cases_give_none():
    assert friedman_from_ranks(block_ranks(np.array([[1.0, 2.0, 3.0]]), True)) == (None, None)
    assert friedman_from_ranks(np.ones((4, 3))) == (None, None)
    assert friedman_from_ranks(np.ones((4, 1))) == (None, None)


@pytest.mark.parametrize("k", sorted(DEMSAR_Q05))
def test_nemenyi_q_matches_demsar_table(k):
    assert nemenyi_q(k) == pytest.approx(DEMSAR_Q05[k], abs=1e-3)


def test_critical_difference_formula():
    # Demšar's example size: k = 5 algorithms, N = 7 blocks.
    assert critical_difference(5, 7) == pytest.approx(2.728 * math.sqrt(5 * 6 / (6 * 7)), abs=2e-3)
    assert critical_difference(5, 21) < critical_difference(5, 7)
    assert critical_difference(1, 7) is None and critical_difference(3, 0) is None


def test_rank_sum_direction_follows_the_indicator_sense():
    high = [10.0, 11.0, 12.0, 13.0, 14.0]
    low = [1.0, 2.0, 3.0, 4.0, 5.0]
    # Fully separated samples of 5: exact two-sided p = 2 / C(10, 5) < 0.05.
    assert 2 / math.comb(10, 5) < 0.05
    assert rank_sum_test(high, low, higher_is_better=True) == "better"
    assert rank_sum_test(high, low, higher_is_better=False) == "worse"
    assert rank_sum_test(low, high, higher_is_better=True) == "worse"
    assert rank_sum_test(low, high, higher_is_better=False) == "better"
    assert rank_sum_test([1.0, 3.0, 5.0, 7.0], [2.0, 4.0, 6.0, 8.0], True) == "tie"
    assert rank_sum_test([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], True) == "tie"
    # Three against three can never reach 0.05 (smallest exact p = 2 / 20).
    assert rank_sum_test([4.0, 5.0, 6.0], [1.0, 2.0, 3.0], True) == "tie"
    assert rank_sum_test([1.0], [2.0, 3.0], True) is None


def test_vargha_delaney_a_hand_computed():
    # reference [1, 2, 3] against other [2, 4]: of the 6 pairs the reference is larger in one
    # (3 > 2) and equal in one (2 = 2): A = (1 + 0.5) / 6 for "higher is better".
    assert vargha_delaney_a([1.0, 2.0, 3.0], [2.0, 4.0], True) == pytest.approx(1.5 / 6)
    # Lower is better: smaller in 1 < 2, 1 < 4, 2 < 4, 3 < 4, equal once: (4 + 0.5) / 6.
    assert vargha_delaney_a([1.0, 2.0, 3.0], [2.0, 4.0], False) == pytest.approx(4.5 / 6)
    assert vargha_delaney_a([5.0, 5.0], [5.0], True) == 0.5


def test_rank_sum_reports_p_and_the_effect_size_of_five_against_five():
    # 5 against 5 with 23 of the 25 pairs won (A = 0.92): exact two-sided p = 8 / 252, the
    # smallest effect at which 5 trials reach p < 0.05; one pair fewer (A = 0.88) does not.
    test = rank_sum([4.0, 7.0, 8.0, 9.0, 10.0], [1.0, 2.0, 3.0, 5.0, 6.0], True)
    assert test["a12"] == pytest.approx(23 / 25)
    assert test["p_value"] == pytest.approx(8 / 252)
    assert test["outcome"] == "better"
    weaker = rank_sum([3.0, 7.0, 8.0, 9.0, 10.0], [1.0, 2.0, 4.0, 5.0, 6.0], True)
    assert weaker["a12"] == pytest.approx(22 / 25)
    assert weaker["p_value"] > 0.05 and weaker["outcome"] == "tie"
    assert rank_sum([1.0], [2.0, 3.0], True) is None


def test_best_and_second_marks():
    means = {"a": 1.0, "b": 3.0, "c": 2.0}
    assert best_marks(means, True) == {"a": None, "b": "best", "c": "second"}
    assert best_marks(means, False) == {"a": "best", "b": None, "c": "second"}
    tied = best_marks({"a": 3.0, "b": 3.0, "c": 1.0, "d": 0.0}, True)
    assert tied == {"a": "best", "b": "best", "c": "second", "d": None}


def constructed_observations(trials: int = 5) -> list[Observation]:
    """3 environments, 3 algorithms: nsga2 best, omopso middle, moead worst on every indicator,
    except on env_c where omopso's HV equals moead's (same samples)."""
    rng = np.random.default_rng(7)
    level = {"nsga2": 3.0, "omopso": 2.0, "moead": 1.0}
    observations = []
    for env in ("env_a", "env_b", "env_c"):
        for algorithm, quality in level.items():
            for trial in range(trials):
                noise = 0.01 * rng.random()
                hv_quality = 1.0 if env == "env_c" and algorithm == "omopso" else quality
                hv = hv_quality / 10 + (0.01 * trial / trials if hv_quality == 1.0 else noise)
                observations += [
                    Observation(env, algorithm, str(trial), "hv", hv),
                    Observation(env, algorithm, str(trial), "igd_plus", 4.0 - quality + noise),
                    Observation(env, algorithm, str(trial), "gd_plus", 5.0 - quality + noise),
                ]
    return observations


def test_summary_marks_arrows_and_ranks_on_a_constructed_case():
    summary = summarise(constructed_observations())
    assert summary["algorithms"] == ["omopso", "nsga2", "moead"]
    for indicator in ("hv", "igd_plus", "gd_plus"):
        cells = summary[indicator]["cells"]["env_a"]
        assert cells["nsga2"]["mark"] == "best" and cells["omopso"]["mark"] == "second"
        assert cells["moead"]["mark"] is None
        # vs_reference: the reference's side; row_vs_reference and the arrow: the row's side.
        assert cells["nsga2"]["vs_reference"] == "worse" and cells["nsga2"]["arrow"] == "↑"
        assert cells["nsga2"]["row_vs_reference"] == "better"
        assert cells["moead"]["vs_reference"] == "better" and cells["moead"]["arrow"] == "↓"
        assert cells["moead"]["row_vs_reference"] == "worse"
        assert cells["moead"]["a12_row"] == 0.0 and cells["nsga2"]["a12_row"] == 1.0
        assert cells["omopso"]["vs_reference"] is None and cells["omopso"]["n"] == 5
        # Fully separated samples: the reference wins every pair against moead, none against
        # nsga2, and the exact two-sided p is 2 / C(10, 5).
        assert cells["moead"]["a12"] == 1.0 and cells["nsga2"]["a12"] == 0.0
        assert cells["moead"]["p_value"] == pytest.approx(2 / math.comb(10, 5))
        assert cells["omopso"]["a12"] is None and cells["omopso"]["p_value"] is None
        assert summary[indicator]["average_ranks"]["nsga2"] == pytest.approx(1.0)
    # env_c, HV: omopso and moead have the same samples -> tie, marks shared.
    env_c = summary["hv"]["cells"]["env_c"]
    assert env_c["moead"]["vs_reference"] == "tie" and env_c["moead"]["arrow"] == "↔"
    assert env_c["omopso"]["mark"] == env_c["moead"]["mark"] == "second"
    hv_ranks = summary["hv"]["average_ranks"]
    assert hv_ranks["omopso"] == pytest.approx((2 + 2 + 2.5) / 3)
    assert hv_ranks["moead"] == pytest.approx((3 + 3 + 2.5) / 3)
    assert summary["overall"]["n_blocks"] == 9
    assert summary["overall"]["average_ranks"]["omopso"] == pytest.approx((8 * 2 + 2.5) / 9)


def test_pooled_friedman_matches_scipy_on_oriented_means():
    observations = constructed_observations()
    summary = summarise(observations)
    algorithms = summary["algorithms"]
    rows = []
    for indicator in ("hv", "igd_plus", "gd_plus"):
        for env in ("env_a", "env_b", "env_c"):
            means = [summary[indicator]["cells"][env][a]["mean"] for a in algorithms]
            rows.append([-m if indicator == "hv" else m for m in means])
    expected = stats.friedmanchisquare(*np.array(rows).T)
    assert summary["overall"]["friedman"]["statistic"] == pytest.approx(expected.statistic)
    assert summary["overall"]["friedman"]["pvalue"] == pytest.approx(expected.pvalue)
    assert summary["overall"]["critical_difference"] == pytest.approx(critical_difference(3, 9))


def test_one_trial_per_cell_still_ranks_but_does_not_test():
    summary = summarise(constructed_observations(trials=1))
    cell = summary["igd_plus"]["cells"]["env_b"]["moead"]
    assert cell["vs_reference"] is None and cell["std"] is None and cell["n"] == 1
    assert summary["igd_plus"]["average_ranks"] == {"omopso": 2.0, "nsga2": 1.0, "moead": 3.0}
    assert summary["igd_plus"]["friedman"]["statistic"] == pytest.approx(6.0)  # N = 3, k = 3


def test_incomplete_blocks_are_left_out_of_the_ranks():
    observations = [
        o for o in constructed_observations() if not (o.env == "env_b" and o.algorithm == "moead")
    ]
    summary = summarise(observations)
    assert summary["hv"]["blocks"] == ["env_a", "env_c"]
    assert "moead" not in summary["hv"]["cells"]["env_b"]


def write_table(path, rows, header="env,algorithm,trial,indicator,value"):
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def test_read_table_keeps_the_last_generation(tmp_path):
    path = write_table(
        tmp_path / "t.csv",
        ["e,omopso,0,0,hv,0.1", "e,omopso,0,5,hv,0.7", "e,omopso,0,3,hv,0.4"],
        header="env,algorithm,trial,generation,indicator,value",
    )
    assert read_table(path) == [Observation("e", "omopso", "0", "hv", 0.7)]


@pytest.mark.parametrize(
    "header, rows, message",
    [
        ("env,algorithm,indicator,value", ["e,a,hv,1"], "lacks the column(s) trial"),
        ("env,algorithm,trial,indicator,value", ["e,a,0,hypervolume,1"], "unknown indicator"),
        ("env,algorithm,trial,indicator,value", [], "no rows"),
        ("env,algorithm,trial,indicator,value", ["e,a,0,hv,high"], "not a number"),
        ("env,algorithm,trial,indicator,value", ["e,a,0,hv,1", "e,a,0,hv,2"], "duplicate"),
        ("env,algorithm,trial,indicator,value", ["e,a,0,hv"], "expected 5 fields"),
    ],
)
def test_read_table_rejects_bad_input(tmp_path, header, rows, message):
    path = write_table(tmp_path / "t.csv", rows, header=header)
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_table(path)


def test_read_table_rejects_empty_and_missing_files(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(UserError, match="is empty"):
        read_table(tmp_path / "empty.csv")
    with pytest.raises(UserError, match="no such file"):
        read_table(tmp_path / "absent.csv")


def test_stats_command_writes_the_summary(tmp_path, capsys):
    rows = [
        f"{o.env},{o.algorithm},{o.trial},{o.indicator},{o.value!r}"
        for o in constructed_observations()
    ]
    table = write_table(tmp_path / "table.csv", rows)
    out = tmp_path / "summary.json"
    assert main(["stats", str(table), "--out", str(out)]) == 0
    summary = json.loads(out.read_text())
    for name in ("hv", "igd_plus", "gd_plus", "overall"):
        assert set(summary[name]) >= {"average_ranks", "friedman", "critical_difference"}
        assert set(summary[name]["friedman"]) == {"statistic", "pvalue"}
    assert summary["gd_plus"]["cells"]["env_a"]["moead"]["vs_reference"] == "better"
    assert summary == json.loads(json.dumps(summarise(read_table(table))))


def test_stats_command_reports_bad_input_on_one_line(tmp_path, capsys):
    table = write_table(tmp_path / "table.csv", ["e,a,0,ipsilon,1"])
    assert main(["stats", str(table)]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown indicator" in err and "\n" not in err


def test_reference_algorithm_can_be_chosen():
    # omopso-plus better than omopso in every trial; with omopso-plus as the reference the
    # arrow in omopso's cell says omopso is worse than it (↓), and omopso-plus has none.
    observations = [
        Observation("env_a", algorithm, str(trial), "hv", value + 0.01 * trial)
        for trial in range(5)
        for algorithm, value in (("omopso", 0.2), ("omopso-plus", 0.8))
    ]
    default = summarise(observations)["hv"]["cells"]["env_a"]
    assert default["omopso-plus"]["vs_reference"] == "worse"
    chosen = summarise(observations, reference="omopso-plus")
    cells = chosen["hv"]["cells"]["env_a"]
    assert chosen["reference_algorithm"] == "omopso-plus"
    assert cells["omopso"]["vs_reference"] == "better" and cells["omopso"]["arrow"] == "↓"
    assert cells["omopso"]["row_vs_reference"] == "worse"
    assert cells["omopso-plus"]["vs_reference"] is None


# --- the signed-rank test of a paired study ------------------------------------------------------


def test_signed_rank_by_hand_without_ties():
    # d = 1..5, all for the reference: W- = 0, and of the 2^5 sign assignments only "all +"
    # and "all -" are that extreme: p = 2 / 32, not significant at 5 trials; 2 / 64 at 6.
    five = signed_rank([2, 3, 4, 5, 6], [1, 1, 1, 1, 1], higher_is_better=True)
    assert five == {"outcome": "tie", "p_value": pytest.approx(2 / 32), "paired_effect": 1.0}
    six = signed_rank([2, 3, 4, 5, 6, 7], [1] * 6, higher_is_better=True)
    assert six["outcome"] == "better" and six["p_value"] == pytest.approx(2 / 64)
    # a lower-is-better indicator: the reference's smaller values are better
    low = signed_rank([1] * 6, [2, 3, 4, 5, 6, 7], higher_is_better=False)
    assert low["outcome"] == "better" and low["paired_effect"] == 1.0
    worse = signed_rank([2, 3, 4, 5, 6, 7], [1] * 6, higher_is_better=False)
    assert worse["outcome"] == "worse" and worse["paired_effect"] == 0.0


def test_signed_rank_by_hand_with_ties_and_zero_differences():
    # d = (3, -1, 2, -2, 5): |d| ranks 4, 1, 2.5, 2.5, 5 (ties share their average rank),
    # W- = 3.5. Sign assignments with a negative rank sum <= 3.5: {}, {1}, {2.5}, {2.5'},
    # {1, 2.5}, {1, 2.5'}: 6 of 32 each side, p = 12 / 32.
    tied = signed_rank([3, -1, 2, -2, 5], [0] * 5, higher_is_better=True)
    assert tied["p_value"] == pytest.approx(12 / 32) and tied["outcome"] == "tie"
    assert tied["paired_effect"] == pytest.approx(3 / 5)
    # a zero difference is dropped (Wilcoxon's convention): d = (0, 1..6) tests as 1..6,
    # p = 2 / 64; in the paired effect it counts half: (6 + 0.5) / 7.
    zero = signed_rank([0, 1, 2, 3, 4, 5, 6], [0] * 7, higher_is_better=True)
    assert zero["p_value"] == pytest.approx(2 / 64) and zero["outcome"] == "better"
    assert zero["paired_effect"] == pytest.approx(6.5 / 7)
    # every difference zero: p = 1, no arrow, no effect
    same = signed_rank([0.3, 0.5, 0.7], [0.3, 0.5, 0.7], higher_is_better=True)
    assert same == {"outcome": "tie", "p_value": 1.0, "paired_effect": 0.5}
    # one nonzero difference among zeros: p = 1 as well
    assert signed_rank([1, 0, 0], [0, 0, 0], True)["p_value"] == pytest.approx(1.0)
    assert signed_rank([1.0], [0.0], True) is None
    with pytest.raises(ValueError):
        signed_rank([1, 2], [1, 2, 3], True)


def _trial_observations(reference: list[float], other: list[float]) -> list[Observation]:
    """Observations of one environment and indicator, trials given out of order (by label)."""
    rows = [Observation("env_a", "omopso", str(t), "hv", v) for t, v in enumerate(reference)]
    rows += [Observation("env_a", "nsga2", str(t), "hv", v) for t, v in enumerate(other)]
    return rows[::-1]


@pytest.mark.slow
def test_summary_pairs_trials_for_the_signed_rank_test():
    # Trials that differ a lot from each other, the reference better by 1 in each of 12
    # (labels 0..11, so that "10" and "11" must be paired by label, not by text order): the
    # rank-sum test sees no difference, the signed-rank test sees it in every trial.
    reference = [10.0 * t for t in range(12)]
    observations = _trial_observations(reference, [v - 1 for v in reference])
    unpaired = summarise(observations)
    assert "paired" not in unpaired and "test" not in unpaired
    cell = unpaired["hv"]["cells"]["env_a"]["nsga2"]
    assert cell["vs_reference"] == "tie" and "paired_effect" not in cell
    paired = summarise(observations, test="signed-rank", paired=True)
    assert paired["paired"] is True and paired["test"] == "signed-rank"
    cell = paired["hv"]["cells"]["env_a"]["nsga2"]
    # the reference better: the row's arrow says the row is worse
    assert cell["vs_reference"] == "better" and cell["row_vs_reference"] == "worse"
    assert cell["arrow"] == "↓"
    assert cell["paired_effect"] == 1.0
    assert cell["p_value"] == pytest.approx(2 / 2**12)
    assert cell["a12"] == unpaired["hv"]["cells"]["env_a"]["nsga2"]["a12"]
    # the rank-sum test on a paired study: its arrows, with the paired effect beside them
    shown = summarise(observations, test="rank-sum", paired=True)
    assert shown["hv"]["cells"]["env_a"]["nsga2"]["vs_reference"] == "tie"
    assert shown["hv"]["cells"]["env_a"]["nsga2"]["paired_effect"] == 1.0
    # Friedman and the ranks do not depend on the test
    assert (
        shown["hv"]["average_ranks"]
        == paired["hv"]["average_ranks"]
        == (unpaired["hv"]["average_ranks"])
    )
    with pytest.raises(UserError, match="needs a paired study"):
        summarise(observations, test="signed-rank")
    with pytest.raises(UserError, match="unknown test"):
        summarise(observations, test="t-test", paired=True)


def test_signed_rank_uses_only_the_trials_both_algorithms_have():
    observations = _trial_observations([5, 6, 7, 8, 9, 10, 11], [4, 5, 6, 7, 8, 9])
    cell = summarise(observations, test="signed-rank", paired=True)["hv"]["cells"]["env_a"]
    assert cell["nsga2"]["p_value"] == pytest.approx(2 / 64)  # six pairs, all for omopso
