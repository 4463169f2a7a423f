"""Sentences of README.md and docs/results.md that quote numbers, checked against the CSVs and
run folders in docs/ that they come from."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from statistics import mean

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _text(name: str) -> str:
    return " ".join((ROOT / name).read_text(encoding="utf-8").split())  # lines joined


def _wall_times(env: str) -> dict[str, float]:
    """algorithm -> the mean final wall time of its runs in the PGMORL-schedule study."""
    walls: dict[str, list[float]] = {}
    for history in (DOCS / f"pgmorl-paper-{env}-study" / "runs").glob("*/*/*/history.csv"):
        with open(history, newline="") as handle:
            last = list(csv.DictReader(handle))[-1]
        walls.setdefault(history.parts[-3], []).append(float(last["wall_time_s"]))
    return {algorithm: mean(values) for algorithm, values in walls.items()}


def _cost_range(env: str) -> str:
    walls = _wall_times(env)
    if "pgmorl" not in walls:
        pytest.skip(f"no run folders of the PGMORL-schedule study on {env} here")
    ratios = [walls["pgmorl"] / w for a, w in walls.items() if a != "pgmorl"]
    return f"{min(ratios):.1f}–{max(ratios):.1f}"


def test_pgmorls_cost_is_quoted_per_environment():
    swimmer, halfcheetah = _cost_range("swimmer"), _cost_range("halfcheetah")
    # the README quotes no results: they are in docs/results.md
    readme, results = _text("README.md"), _text("docs/results.md")
    assert f"{swimmer} times the wall time of one of the others on swimmer" in results
    assert f"{halfcheetah} times on halfcheetah" in results
    assert "12–13 times the wall time" not in readme + results
    assert f"could have run {halfcheetah} times its budget" in _text("docs/results.md")


def _overall_ranks(table: Path) -> tuple[dict[str, float], float]:
    ranks, cd = {}, None
    for line in table.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == "Nemenyi CD":
            cd = float(cells[-1])
        elif len(cells) == 5 and re.fullmatch(r"[\d.]+", cells[-1]):
            ranks[cells[0]] = float(cells[-1])
    assert cd is not None
    return ranks, cd


def test_the_panels_top_group_is_counted_from_its_ranks():
    ranks, cd = _overall_ranks(DOCS / "panel" / "ranks.md")
    best = min(ranks.values())
    inside = sorted((r, a) for a, r in ranks.items() if r - best <= cd)
    words = {7: "seven", 8: "eight", 9: "nine"}
    assert inside[-1][1] == "NSGA-II" and len(inside) == 8
    readme, results = _text("README.md"), _text("docs/results.md")
    assert f"the first {words[len(inside)]} are not separated" in results
    assert "first seven" not in readme and "first seven are not separated" not in results


def test_the_hopper_reading_says_whose_steps_it_counts():
    """The budget fractions are of the most steps any run spent, not of OMOPSO-RL's own."""
    results = _text("docs/results.md")
    assert "stops rising after 10 % of the steps" not in results
    with open(DOCS / "panel-full" / "budgets.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["env"] == "mo-hopper-v5"]
    most = max(int(r["steps"]) for r in rows)
    omopso = sorted(int(r["steps"]) for r in rows if r["algorithm"] == "omopso")
    assert (
        f"by {most // 10:,} steps (10 % of the most steps any hopper run spent, {most:,}" in results
    )
    assert (
        f"spend {omopso[0]:,}–{omopso[-1]:,} steps on them (mean {round(mean(omopso)):,})"
        in results
    )
    ended = sum(s <= most // 10 for s in omopso)
    assert ended == 1 and "one of its five runs had ended" in results


# --- the committed report files, read the way the sentences quote them ---------------------------

NAMES = {
    "omopso": "OMOPSO-RL",
    "omopso-plus": "OMOPSO-RL+",
    "nsga2": "NSGA-II",
    "nsga3": "NSGA-III",
    "moead": "MOEA/D",
    "smsemoa": "SMS-EMOA",
    "mopso-cd": "MOPSO-CD",
    "cmopso": "CMOPSO",
    "spea2": "SPEA2",
    "agemoea2": "AGE-MOEA-II",
    "cmaes-ws": "CMA-ES-WS",
    "pgmorl": "PGMORL",
}
HIGHER = {"hv", "eum", "cardinality"}


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def _finals(folder: str) -> dict[tuple[str, str, str], list[float]]:
    """(env, algorithm, indicator) -> the held-out values of the trials, in trial order."""
    out: dict[tuple[str, str, str], dict[int, float]] = {}
    for r in _rows(DOCS / folder / "final_indicators.csv"):
        if r["returns"] == "held-out":
            key = (r["env"], r["algorithm"], r["indicator"])
            out.setdefault(key, {})[int(r["trial"])] = float(r["value"])
    return {k: [v[t] for t in sorted(v)] for k, v in out.items()}


def _table(folder: str, utility: bool = False) -> dict[tuple[str, str, str], dict[str, str]]:
    name = "table_utility.csv" if utility else "table.csv"
    return {(r["env"], r["algorithm"], r["indicator"]): r for r in _rows(DOCS / folder / name)}


def _rank_sum_p(a: list[float], b: list[float]) -> float:
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


def _means_by_block(folder: str, indicators, envs=None, utility=False):
    blocks: dict[tuple[str, str], dict[str, float]] = {}
    for (env, algorithm, indicator), r in _table(folder, utility).items():
        if indicator in indicators and (envs is None or env in envs):
            blocks.setdefault((env, indicator), {})[algorithm] = float(r["mean"])
    return blocks


def _pooled_ranks(folder: str, indicators=("hv", "igd_plus", "gd_plus"), envs=None, utility=False):
    """Average rank of each algorithm over the environment × indicator blocks (1 = best)."""
    from scipy.stats import rankdata

    ranks: dict[str, list[float]] = {}
    for (_, indicator), means in _means_by_block(folder, indicators, envs, utility).items():
        algorithms = list(means)
        sign = -1 if indicator in HIGHER else 1
        for algorithm, rank in zip(
            algorithms, rankdata([sign * means[a] for a in algorithms]), strict=True
        ):
            ranks.setdefault(algorithm, []).append(float(rank))
    return {a: round(mean(r), 2) for a, r in ranks.items()}


def _best(folder: str, indicator: str, utility: bool = False) -> dict[str, str]:
    """env -> the algorithm with the best mean of the indicator."""
    blocks = _means_by_block(folder, {indicator}, utility=utility)
    pick = max if indicator in HIGHER else min
    return {env: pick(m, key=m.get) for (env, _), m in blocks.items()}


def _arrows(folder: str, indicator: str, arrow: str, utility: bool = False) -> dict[str, set[str]]:
    """algorithm -> the environments where its row has that arrow against the reference."""
    out: dict[str, set[str]] = {}
    for (env, algorithm, ind), r in _table(folder, utility).items():
        if ind == indicator and r["arrow"] == arrow:
            out.setdefault(algorithm, set()).add(env)
    return out


def _sample_efficiency(folder: str) -> dict[tuple[str, str], float | None]:
    return {
        (r["env"], r["algorithm"]): float(r["fraction"]) if r["fraction"] else None
        for r in _rows(DOCS / folder / "sample_efficiency.csv")
    }


def _md_rows(path: Path) -> list[list[str]]:
    return [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in path.read_text(encoding="utf-8").splitlines()
        if line.startswith("|")
    ]


def _run_costs(folder: str) -> list[tuple[str, str, int, float, float]]:
    """(env, algorithm name, runs, wall time per run in s, steps/s) of run_costs.md."""
    return [
        (c[0], c[1], int(c[2]), float(c[3]), float(c[5].replace(",", "")))
        for c in _md_rows(DOCS / folder / "run_costs.md")
        if len(c) == 6 and c[2].isdigit()
    ]


def _forward_maxima(study: str, env: str, algorithm: str) -> list[float]:
    """The largest held-out forward return of each trial's final set."""
    out = []
    for held_out in sorted((DOCS / study / "runs" / env / algorithm).glob("trial_*/held_out.csv")):
        out.append(max(float(r["forward"]) for r in _rows(held_out)))
    return out


# --- the benchmark study ---------------------------------------------------------------------


def test_the_bench_studys_two_omopso_variants_per_environment():
    finals, results = _finals("bench"), _text("docs/results.md")
    short = {"mo-hopper-v5": "hopper", "mo-swimmer-v5": "swimmer", "mo-reacher-v5": "reacher"}
    higher, p = [], {}
    for env in {k[0] for k in finals}:
        plus, paper = finals[(env, "omopso-plus", "hv")], finals[(env, "omopso", "hv")]
        higher.append(mean(plus) > mean(paper))
        p[env] = _rank_sum_p(plus, paper)
    assert sum(higher) == 6 and "higher mean on six of the seven environments" in results
    assert max(p.values()) < 0.85 and min(p.values()) > 0.05
    assert f"p = {p['mo-hopper-v5']:.3f} on hopper and swimmer" in results
    assert round(p["mo-hopper-v5"], 3) == round(p["mo-swimmer-v5"], 3) == 0.095
    assert f"{p['mo-reacher-v5']:.2f} on reacher" in results
    others = [v for e, v in p.items() if e not in short]
    assert f"{min(others):.2f}–{max(others):.2f} elsewhere" in results
    fractions = _sample_efficiency("bench")
    percent = {
        e: round(100 * fractions[(f"mo-{e}-v5", "omopso-plus")])
        for e in ("hopper", "ant", "swimmer", "halfcheetah")
    }
    assert (
        f"{percent['hopper']} % of the steps on hopper, {percent['ant']} % on ant, "
        f"{percent['swimmer']} % on swimmer and {percent['halfcheetah']} % on halfcheetah"
    ) in results
    assert fractions[("mo-walker2d-v5", "omopso-plus")] is None


def test_the_bench_studys_pooled_ranks_and_friedman_p():
    from scipy.stats import chi2

    ranks, cd = _overall_ranks(DOCS / "bench" / "ranks.md")
    ranks = {a: r for a, r in ranks.items() if a in NAMES.values()}
    results = _text("docs/results.md")
    assert len(ranks) == 6 and min(ranks, key=ranks.get) == "OMOPSO-RL+"
    assert f"best pooled average rank of the six ({ranks['OMOPSO-RL+']:.2f})" in results
    gap = ranks["OMOPSO-RL"] - ranks["OMOPSO-RL+"]
    assert gap < cd and f"({gap:.2f}) is far" in results
    assert f"critical difference ({cd:.2f})" in results
    chi = next(c for c in _md_rows(DOCS / "bench" / "ranks.md") if c[0] == "Friedman χ²")
    p = chi2.sf(float(chi[-1]), len(ranks) - 1)
    assert f"(χ² = {float(chi[-1]):.1f}, p = {p:.0e})" in results
    assert max(ranks, key=ranks.get) == "MOEA/D"


# --- the confirmation and the longer study ---------------------------------------------------


def test_the_confirmation_studys_p_values():
    finals, results = _finals("confirm"), _text("docs/results.md")
    quoted = {
        "hopper": "0.34",
        "walker2d": "0.52",
        "ant": "0.19",
        "humanoid": "0.52",
        "halfcheetah": "0.19",
        "swimmer": "0.12",
    }
    for env, text in quoted.items():
        plus = finals[(f"mo-{env}-v5", "omopso-plus", "hv")]
        paper = finals[(f"mo-{env}-v5", "omopso", "hv")]
        assert f"{_rank_sum_p(plus, paper):.2f}" == text
        assert f"{env} ({mean(plus):.3f}" in results
        assert f"{mean(paper):.3f}, p = {text})" in results
    reacher = _rank_sum_p(
        finals[("mo-reacher-v5", "omopso-plus", "hv")], finals[("mo-reacher-v5", "omopso", "hv")]
    )
    assert f"**p = {reacher:.3f}**, the one significant" in results
    fractions = _sample_efficiency_md("confirm")
    assert [fractions[e] for e in ("hopper", "ant", "walker2d")] == ["0.62", "0.67", "0.89"]
    assert "62 % of the steps on hopper, 67 % on ant and 89 % on walker2d" in results


def _sample_efficiency_md(folder: str) -> dict[str, str]:
    return {
        c[0][3:-3]: c[-1]
        for c in _md_rows(DOCS / folder / "sample_efficiency.md")
        if c[0].startswith("mo-") and c[1] == "OMOPSO-RL+"
    }


def test_the_longer_studys_table_is_its_final_indicators():
    """The table's means, SDs and p-values, recomputed (reacher's p is 0.105, walker2d's SD 0.0425)."""
    from statistics import stdev

    finals, results = _finals("longer"), _text("docs/results.md")
    higher_paper = 0
    for env in sorted({k[0] for k in finals}):
        paper, plus = finals[(env, "omopso", "hv")], finals[(env, "omopso-plus", "hv")]
        cells = [f"{mean(v):.3f} ± {stdev(v):.3f}" for v in (paper, plus)]
        cells[0 if mean(paper) > mean(plus) else 1] = (
            f"**{cells[0 if mean(paper) > mean(plus) else 1]}**"
        )
        row = f"| {env} | {cells[0]} | {cells[1]} | {_rank_sum_p(paper, plus):.2f} |"
        assert row in results, row
        higher_paper += mean(paper) > mean(plus)
    assert higher_paper == 5 and "OMOPSO-RL has the higher HV on five environments" in results
    ranks = _md_rows(DOCS / "longer" / "ranks.md")
    overall = {c[0]: c[-1] for c in ranks}
    assert f"OMOPSO-RL {overall['OMOPSO-RL']}, OMOPSO-RL+ {overall['OMOPSO-RL+']}" in results
    assert f"(Friedman p = {float(overall['Friedman p-value']):.2f})" in results


def test_the_effect_sizes_table_and_the_five_trial_threshold():
    from scipy.stats import mannwhitneyu

    results = _text("docs/results.md")
    order = ["reacher", "hopper", "walker2d", "ant", "humanoid", "halfcheetah", "swimmer"]
    a12 = {}
    for study, label in [
        ("bench", "bench (5 trials)"),
        ("confirm", "confirm (10 trials)"),
        ("longer", "longer (8 trials, 40 generations)"),
    ]:
        table = _table(study)
        a12[study] = {
            e: float(table[(f"mo-{e}-v5", "omopso-plus", "hv")]["a12_row"]) for e in order
        }
        row = f"| {label} | " + " | ".join(f"{a12[study][e]:.2f}" for e in order) + " |"
        assert row in results, row
    # 23 of 25 pairs won is the least that reaches p < 0.05 at 5 against 5
    won_23 = mannwhitneyu([4, 5, 6, 7, 8], [0, 1, 2, 3, 5.5], alternative="two-sided").pvalue
    won_22 = mannwhitneyu([4, 5, 6, 7, 8], [0, 1, 2, 3, 6.5], alternative="two-sided").pvalue
    assert won_23 < 0.05 < won_22 and "only from 0.92 (23 of the 25 pairs won)" in results
    assert all(0.08 < v < 0.92 for s in a12.values() for v in s.values())
    both = [e for e in order if a12["confirm"][e] > 0.6 and a12["longer"][e] > 0.6]
    assert both == [] and "walker2d comes closest, 0.59 and 0.72" in results
    assert float(_table("confirm")[("mo-reacher-v5", "omopso-plus", "hv")]["p_value"]) < 0.05
    assert "the confirmation study's reacher, 0.14, is significant at its 10 trials" in results


# --- the panel -------------------------------------------------------------------------------


def test_the_panels_winners_and_significant_differences():
    results = _text("docs/results.md")
    hv = _best("panel", "hv")
    assert [hv[f"mo-{e}-v5"] for e in ("hopper", "walker2d")] == ["omopso-plus"] * 2
    assert [hv[f"mo-{e}-v5"] for e in ("ant", "humanoid")] == ["spea2"] * 2
    assert [hv[f"mo-{e}-v5"] for e in ("halfcheetah", "swimmer")] == ["smsemoa"] * 2
    assert hv["mo-reacher-v5"] == "cmaes-ws"
    assert _arrows("panel", "hv", "↑") == {"spea2": {"mo-humanoid-v5"}}
    for indicator, utility in [("igd_plus", False), ("gd_plus", False), ("eum", True)]:
        assert "mo-humanoid-v5" in _arrows("panel", indicator, "↑", utility)["spea2"]
    gd = _best("panel", "gd_plus")
    assert {e for e, a in gd.items() if a == "cmopso"} == _arrows("panel", "gd_plus", "↑")["cmopso"]
    eum = _best("panel", "eum", utility=True)
    assert (
        sum(eum[e] == hv[e] for e in hv) == 4
        and "same winner as HV on four environments" in results
    )
    worse = {a: len(e) for a, e in _arrows("panel", "hv", "↓").items()}
    assert worse == {
        "nsga2": 2,
        "nsga3": 2,
        "moead": 5,
        "mopso-cd": 2,
        "cmaes-ws": 2,
        "cmopso": 1,
        "spea2": 1,
    }
    assert (
        "NSGA-II's on 2 environments, NSGA-III's on 2, MOEA/D's on 5, MOPSO-CD's on 2, "
        "CMA-ES-WS's on 2 and CMOPSO's and SPEA2's on 1 each" in results
    )
    assert len(_arrows("panel", "igd_plus", "↓")["mopso-cd"]) == 3
    assert "in IGD+ on three environments" in results


def test_the_panels_ranks_costs_and_early_generations():
    results = _text("docs/results.md")  # the README quotes no results (its first test)
    ranks = _pooled_ranks("panel")
    order = sorted(ranks, key=ranks.get)
    assert order[:4] == ["omopso-plus", "cmopso", "omopso", "spea2"]
    spread = ranks["spea2"] - ranks["omopso-plus"]
    assert f"(4.24) are within {spread:.2f} of it" in results
    assert (
        order.index("mopso-cd") == 8
        and "MOPSO-CD, the other swarm pymoo ships, is ninth of eleven" in results
    )
    costs = _run_costs("panel")
    per_algorithm: dict[str, float] = {}
    for _, algorithm, runs, wall, _ in costs:
        per_algorithm[algorithm] = per_algorithm.get(algorithm, 0.0) + runs * wall
    total = round(sum(per_algorithm.values()))
    assert f"summed {total:,} s" in results
    assert f"{round(per_algorithm['CMA-ES-WS'])} s for CMA-ES-WS's 35 runs" in results
    assert f"{round(per_algorithm['MOEA/D']):,} s for MOEA/D's" in results
    budgets = _rows(DOCS / "panel" / "budgets.csv")
    assert len(budgets) == 385 and {(r["evaluations"], r["episodes"]) for r in budgets} == {
        ("420", "1260")
    }
    reached: dict[str, int] = {}
    for (_, algorithm), fraction in _sample_efficiency("panel").items():
        reached[algorithm] = reached.get(algorithm, 0) + (fraction is not None)
    assert max(reached.values()) == 4 and "on at most four environments each" in results
    assert {a for a, n in reached.items() if n} == {
        "omopso-plus",
        "spea2",
        "agemoea2",
        "smsemoa",
        "cmopso",
        "nsga2",
        "cmaes-ws",
    }
    early = _budget_fraction_ranks("panel")
    assert min(early, key=lambda a: early[a][0]) == "OMOPSO-RL"
    assert f"({early['OMOPSO-RL'][0]:.2f}, ahead of SPEA2's {early['SPEA2'][0]:.2f})" in results
    assert all(early["OMOPSO-RL+"][i] < early["OMOPSO-RL"][i] for i in (1, 2, 3))


def _budget_fraction_ranks(folder: str) -> dict[str, list[float]]:
    """Average rank of each algorithm's mean training HV at 10, 25, 50 and 100 % (rounded means)."""
    from scipy.stats import rankdata

    table: dict[str, dict[str, list[float]]] = {}
    for c in _md_rows(DOCS / folder / "budget_fractions.md"):
        if c[0].startswith("mo-"):
            table.setdefault(c[0], {})[c[1]] = [float(x.split("±")[0]) for x in c[2:6]]
    algorithms = list(next(iter(table.values())))
    out = {a: [] for a in algorithms}
    for i in range(4):
        ranks = {a: [] for a in algorithms}
        for hv in table.values():
            for a, r in zip(algorithms, rankdata([-hv[a][i] for a in algorithms]), strict=True):
                ranks[a].append(float(r))
        for a in algorithms:
            out[a].append(round(mean(ranks[a]), 2))
    return out


def test_como_cmaes_pooled_test_on_the_bi_objective_environments():
    friedman = {c[0]: c[-1] for c in _md_rows(DOCS / "panel-como" / "ranks.md")}
    p = float(friedman["Friedman p-value"])
    assert f"finds no difference (pooled p = {p:.2f})" in _text("docs/results.md")


# --- the panel at full length ----------------------------------------------------------------


def test_the_panels_ranks_on_the_two_full_length_environments():
    results = _text("docs/results.md")
    two = {"mo-halfcheetah-v5", "mo-hopper-v5"}
    bench = _pooled_ranks("panel", envs=two)
    assert sorted(bench, key=bench.get)[:5] == [
        "omopso",
        "omopso-plus",
        "spea2",
        "smsemoa",
        "cmopso",
    ]
    assert (
        f"OMOPSO-RL is first ({bench['omopso']:.2f}) and OMOPSO-RL+ second ({bench['omopso-plus']:.2f})"
        in results
    )
    assert (
        sorted(bench, key=bench.get).index("nsga2") == 7
        and f"NSGA-II eighth ({bench['nsga2']:.2f})" in results
    )
    full = _pooled_ranks("panel-full")
    order = sorted(full, key=full.get)
    assert order.index("omopso") == 8 and f"ninth of eleven ({full['omopso']:.2f})" in results
    assert order.index("omopso-plus") == 5 and f"sixth ({full['omopso-plus']:.2f})" in results
    gap = full["omopso"] - full["agemoea2"]
    assert f"({gap:.2f} against 6.16;" in results
    gd = _pooled_ranks("panel-full", indicators=("gd_plus",))
    best_gd = sorted(a for a, r in gd.items() if r == min(gd.values()))
    assert (
        best_gd == ["agemoea2", "cmopso"]
        and "the best GD+ rank, shared with AGE-MOEA-II (1.50)" in results
    )
    igd = _pooled_ranks("panel-full", indicators=("igd_plus",))
    assert min(igd, key=igd.get) == "cmopso"


def test_the_full_length_hopper_reading():
    results = _text("docs/results.md")
    fractions = {
        a: f for (e, a), f in _sample_efficiency("panel-full").items() if e == "mo-hopper-v5"
    }
    reached = {a: f for a, f in fractions.items() if f is not None}
    low = sorted(f for f in reached.values() if f < 0.5)
    assert len(reached) == 8 and len(low) == 7
    assert f"{round(100 * low[0])}–{round(100 * low[-1])} % of its mean steps" in results
    assert "Eight algorithms reach its final training HV, seven of them" in results
    assert f"(OMOPSO-RL+ with {round(100 * reached['omopso-plus'])} %)" in results
    table = _table("panel-full")
    hopper = {
        i: (
            float(table[("mo-hopper-v5", "omopso-plus", i)]["mean"]),
            float(table[("mo-hopper-v5", "omopso", i)]["mean"]),
        )
        for i in ("hv", "igd_plus", "gd_plus")
    }
    behind = [i for i, (plus, paper) in hopper.items() if (plus < paper) == (i == "hv")]
    assert behind == ["hv", "igd_plus"]
    plus, paper = hopper["igd_plus"]
    assert f"holds on hopper's HV and IGD+ alone (IGD+ {plus:.0f} against {paper:.0f})" in results
    assert not any(
        r["arrow"] in "↑↓" and r["arrow"] for k, r in table.items() if k[0] == "mo-hopper-v5"
    )
    steps: dict[str, list[int]] = {}
    for r in _rows(DOCS / "panel-full" / "budgets.csv"):
        if r["env"] == "mo-hopper-v5":
            steps.setdefault(r["algorithm"], [0, 0])
            steps[r["algorithm"]][0] += int(r["steps"])
            steps[r["algorithm"]][1] += int(r["episodes"])
    length = {a: round(s / e) for a, (s, e) in steps.items()}
    assert (length["cmaes-ws"], length["nsga3"], length["mopso-cd"]) == (44, 56, 76)
    assert f"{length['omopso']} and {length['omopso-plus']} for OMOPSO-RL and OMOPSO-RL+" in results
    five = [length[a] for a in ("spea2", "agemoea2", "cmopso", "smsemoa", "nsga2")]
    assert f"and {min(five)}–{max(five)} for SPEA2" in results
    runs = _finals("panel-full")[("mo-hopper-v5", "omopso", "hv")]
    assert (
        sorted(round(v, 2) for v in runs)[-2:] == [0.78, 0.80] and sum(v < 0.05 for v in runs) == 3
    )


# --- PGMORL ----------------------------------------------------------------------------------


def test_pgmorl_at_one_million_steps():
    results = _text("docs/results.md")
    steps = {r["algorithm"]: int(r["steps"]) for r in _rows(DOCS / "pgmorl" / "budgets.csv")}
    assert steps.pop("pgmorl") == 955_584 and set(steps.values()) == {1_000_000}
    table = _table("pgmorl")
    for (_, algorithm, indicator), r in table.items():
        if algorithm != "pgmorl" and indicator in ("hv", "igd_plus"):
            assert round(float(r["p_value"]), 3) == 0.008 and float(r["a12_row"]) == 1.0
    fractions = [
        float(c[-1])
        for c in _md_rows(DOCS / "pgmorl" / "sample_efficiency.md")
        if c[0].startswith("mo-")
    ]
    assert (
        f"{round(100 * min(fractions))}–{round(100 * max(fractions))} % of PGMORL's steps"
        in results
    )


def _against_pgmorl_row(folder: str, algorithm: str) -> str:
    cells = []
    for utility, indicator in [
        (False, "hv"),
        (False, "igd_plus"),
        (False, "gd_plus"),
        (True, "eum"),
        (True, "cardinality"),
    ]:
        r = _table(folder, utility)[(f"mo-{folder.split('-')[-1]}-v5", algorithm, indicator)]
        p = f"{float(r['p_value']):.3f}"
        cells.append(
            f"{f'**{p}**' if float(r['p_value']) < 0.05 else p} ({float(r['a12_row']):.2f})"
        )
    return f"| {NAMES[algorithm]} | " + " | ".join(cells) + " |"


@pytest.mark.parametrize("env", ["swimmer", "halfcheetah"])
def test_the_tests_against_pgmorl_at_its_own_schedule(env):
    results = _text("docs/results.md")
    for algorithm in ("omopso", "omopso-plus", "nsga2", "smsemoa", "agemoea2"):
        row = _against_pgmorl_row(f"pgmorl-paper-{env}", algorithm)
        assert row in results, row
    costs = {a: (wall, speed) for _, a, _, wall, speed in _run_costs(f"pgmorl-paper-{env}")}
    pgmorl = costs.pop("PGMORL")
    slower = [speed / pgmorl[1] for _, speed in costs.values()]
    assert (
        f"PGMORL runs {min(slower):.1f}–{max(slower):.1f} times fewer steps per second" in results
    )
    hours = 5 * (pgmorl[0] + sum(w for w, _ in costs.values())) / 3600
    assert (
        f"{hours:.1f} hours of one core here, PGMORL's five runs {5 * pgmorl[0] / 3600:.1f}"
        in results
    )


def test_the_swimmer_reading_at_pgmorls_schedule():
    results, study, env = _text("docs/results.md"), "pgmorl-paper-swimmer-study", "mo-swimmer-v5"
    table = _table("pgmorl-paper-swimmer")
    hv_p = {
        a: float(table[(env, a, "hv")]["p_value"]) for a in ("omopso-plus", "smsemoa", "agemoea2")
    }
    assert f"p = {hv_p['omopso-plus']:.3f} (OMOPSO-RL+) and {hv_p['agemoea2']:.3f}" in results
    assert (
        f"only SMS-EMOA's reaches p = {hv_p['smsemoa']:.3f}" in results and hv_p["smsemoa"] < 0.05
    )
    assert "stay at p = 0.056–0.095 at 5 trials" not in results
    pgmorl, nsga2 = _forward_maxima(study, env, "pgmorl"), _forward_maxima(study, env, "nsga2")
    assert f"forward return of {min(pgmorl):.0f}–{max(pgmorl):.0f} in every trial" in results
    assert f"(NSGA-II's {min(nsga2):.0f}–{max(nsga2):.0f})" in results
    fast = [
        [f for f in _forward_maxima(study, env, a) if f > 60]
        for a in ("omopso", "omopso-plus", "smsemoa", "agemoea2")
    ]
    assert (
        f"reach {min(map(min, fast)):.0f}–{max(map(max, fast)):.0f} in {min(map(len, fast))}–{max(map(len, fast))} of their 5 trials"
        in results
    )
    finals = _finals("pgmorl-paper-swimmer")
    slow = finals[(env, "nsga2", "hv")] + finals[(env, "pgmorl", "hv")]
    assert max(slow) < 0.47 and "held-out HV never passes 0.47" in results


def test_the_halfcheetah_reading_at_pgmorls_schedule():
    results = _text("docs/results.md")
    study, env = "pgmorl-paper-halfcheetah-study", "mo-halfcheetah-v5"
    pgmorl = _forward_maxima(study, env, "pgmorl")
    quoted = ", ".join(f"{v:,.0f}" for v in pgmorl)
    assert f"{min(pgmorl):,.0f}–{max(pgmorl):,.0f} (five trials: {quoted})" in results
    others = {
        a: _forward_maxima(study, env, a)
        for a in ("omopso", "omopso-plus", "nsga2", "smsemoa", "agemoea2")
    }
    everything = [v for values in others.values() for v in values]
    assert f"fastest reach {min(everything):,.0f}–{max(everything):,.0f}" in results
    reach = {a: [v for v in values if v >= min(pgmorl)] for a, values in others.items()}
    assert {a for a, v in reach.items() if v} == {"omopso-plus", "agemoea2"}
    assert len(reach["omopso-plus"]) == 4 and len(reach["agemoea2"]) == 2
    rounds = {
        c[0]: c
        for c in _md_rows(DOCS / "pgmorl-paper-halfcheetah" / "pgmorl_rounds.md")
        if len(c) == 7
    }
    gain = {
        a: (
            float(c[3].split("±")[0]) - float(c[2].split("±")[0]),
            float(c[6].split("±")[0]) - float(c[5].split("±")[0]),
        )
        for a, c in rounds.items()
        if a in NAMES.values()
    }
    pg = gain.pop("PGMORL")
    assert f"adds {pg[0]:.3f} HV and {pg[1]:.0f} EUM" in results
    assert (
        f"at most {max(g[0] for g in gain.values()):.3f} and {max(g[1] for g in gain.values()):.0f}"
        in results
    )
    warm_up = 4_052_160 / 5_100_000
    assert f"({round(100 * warm_up)} % of the budget)" in results


# --- paired against unpaired trials ----------------------------------------------------------


def test_the_paired_studys_ratios_and_tests():
    results = _text("docs/results.md")
    rows = [
        [c.strip() for c in line.split("|")]
        for line in (DOCS / "paired" / "pairing_power_10.md")
        .read_text(encoding="utf-8")
        .splitlines()
        if line.startswith("mo-") and "(10/10)" in line
    ]
    paired, unpaired = mean(float(r[3]) for r in rows), mean(float(r[4]) for r in rows)
    assert f"is {paired:.2f} paired against {unpaired:.2f} unpaired" in results
    assert f"about 1/{paired:.2f}² ≈ {1 / round(paired, 2) ** 2:.1f} times" in results
    p = {r[0].split()[0]: float(r[5]) for r in rows}
    smallest = sorted(p, key=p.get)[:2]
    assert smallest == ["mo-walker2d-v5", "mo-hopper-v5"] and min(p.values()) > 0.05
    assert f"walker2d {p['mo-walker2d-v5']:.3f}, hopper {p['mo-hopper-v5']:.3f}" in results
    friedman = next(c for c in _md_rows(DOCS / "paired" / "ranks.md") if c[0] == "Friedman p-value")
    assert f"p = {float(friedman[1]):.2f} on HV and {float(friedman[-1]):.2f} pooled" in results
    flipped = [r[0].split()[0][3:-3] for r in rows if float(r[7]) * float(r[8]) < 0]
    assert flipped == ["hopper", "humanoid", "swimmer"] and "(hopper, humanoid, swimmer)" in results


# -- the protocols' table (docs/results.md, "The same runs under the morl-baselines protocol") --

PROTOCOL_STUDIES = (
    "pgmorl-paper-swimmer",
    "pgmorl-paper-halfcheetah",
    "swarm-full-paired",
    "panel-full-paired",
)
PROTOCOL_HEADING = "### The same runs under the morl-baselines protocol"


def _indicator_means(path: Path) -> dict[tuple[str, str, str], float]:
    """(env, algorithm, indicator) -> the mean over trials in a final_indicators.csv."""
    values: dict[tuple[str, str, str], list[float]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            key = (row["env"], row["algorithm"], row["indicator"])
            values.setdefault(key, []).append(float(row["value"]))
    return {key: mean(v) for key, v in values.items()}


def protocol_rows(study: str) -> list[list[str]]:
    """The table's rows of one study: both protocols' means, formatted as the table prints."""
    from omopso_rl.algorithms.names import display_name

    paper = _indicator_means(DOCS / study / "final_indicators.csv")
    field = _indicator_means(DOCS / study / "morl-baselines" / "final_indicators.csv")
    rows = []
    for env, algorithm, indicator in paper:
        if indicator != "hv":
            continue
        rows.append(
            [
                study,
                env,
                display_name(algorithm),
                f"{paper[(env, algorithm, 'hv')]:.3f}",
                f"{paper[(env, algorithm, 'eum')]:.1f}",
                f"{paper[(env, algorithm, 'hv_abs')]:.4g}",
                f"{field[(env, algorithm, 'eum')]:.2f}",
                f"{field[(env, algorithm, 'hv_abs')]:.4g}",
            ]
        )
    return rows


def test_the_protocols_table_is_the_committed_reports_means():
    text = (DOCS / "results.md").read_text(encoding="utf-8")
    assert PROTOCOL_HEADING in text
    section = text.split(PROTOCOL_HEADING, 1)[1].split("\n#", 1)[0]
    quoted = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in section.splitlines()
        if line.startswith("| ") and any(f"| {s} |" in line for s in PROTOCOL_STUDIES)
    ]
    expected = [row for study in PROTOCOL_STUDIES for row in protocol_rows(study)]
    assert quoted == expected


# -- the policy set-ups' table (docs/results.md, "Policy set-ups at full length") ---------------

SETUP_HEADING = "## Policy set-ups at full length"
SETUPS = ("paper", "linear-norm", "norm")


def _section(heading: str, document: str = "results.md") -> str:
    """The text of ``document`` (in docs/) from ``heading`` to the next section heading of its
    level or a higher one (``##`` at the highest: a ``# `` line in a code block is a comment)."""
    text = (DOCS / document).read_text(encoding="utf-8")
    level = len(heading) - len(heading.lstrip("#"))
    return re.split(rf"\n#{{2,{level}}} ", text.split(heading, 1)[1], maxsplit=1)[0]


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row."""
    return [c.strip() for c in line.strip().strip("|").split("|")]


def setup_rows(folder: str = "setup-full") -> list[list[str]]:
    """The set-up table's rows from a committed comparison.json: per environment and
    algorithm the mean HV (one normalisation), EUM, policies and held-out episode length of
    each set-up, formatted as the table prints them."""
    import json

    from omopso_rl.algorithms.names import display_name

    data = json.loads((DOCS / folder / "comparison.json").read_text(encoding="utf-8"))
    means = {(m["env"], m["algorithm"], m["setup"]): m for m in data["means"]}
    rows = []
    for env, algorithm in dict.fromkeys((m["env"], m["algorithm"]) for m in data["means"]):
        cells = [env, display_name(algorithm)]
        for name, digits in (("hv", 3), ("eum", 0), ("cardinality", 1), ("episode_length", 0)):
            for setup in SETUPS:
                m = means.get((env, algorithm, setup))
                cells.append("–" if m is None else f"{m[name]:.{digits}f}")
        rows.append(cells)
    return rows


def test_the_set_up_table_is_the_committed_comparison():
    quoted = [
        _cells(line) for line in _section(SETUP_HEADING).splitlines() if line.startswith("| mo-")
    ]
    quoted = [row for row in quoted if len(row) == 2 + 4 * len(SETUPS)]  # not the tests' rows
    assert quoted == setup_rows()


def test_the_set_up_tests_are_the_committed_comparison_s():
    import json

    data = json.loads((DOCS / "setup-full" / "comparison.json").read_text(encoding="utf-8"))
    found = {(t["env"], t["setup"], t["indicator"]): t for t in data["tests"]}
    rows = [
        _cells(line)
        for line in _section(SETUP_HEADING).splitlines()
        if line.startswith("| mo-") and " of 12, " in line
    ]
    assert len(rows) == 4
    for env, setup, *cells in rows:
        for indicator, cell in zip(("hv", "hv_abs", "eum"), cells, strict=True):
            test = found[(env, setup, indicator)]
            assert cell == f"{test['better_in']} of {test['blocks']}, {test['p_holm']:.3f}"


def worst_run_rows(folder: str) -> list[list[str]]:
    """The rows of a results.md table of held-out HV and EUM with each algorithm's worst run,
    from a committed report's table.csv, table_utility.csv and worst_runs.csv, in the report's
    order, formatted as results.md prints them (marks dropped)."""
    from omopso_rl.algorithms.names import display_name

    table, utility = _table(folder), _table(folder, utility=True)
    worst = {(r["env"], r["algorithm"]): r for r in _rows(DOCS / folder / "worst_runs.csv")}
    rows, previous = [], None
    for env, algorithm in worst:
        hv, eum = table[(env, algorithm, "hv")], utility[(env, algorithm, "eum")]
        bad = worst[(env, algorithm)]
        rows.append(
            [
                env if env != previous else "",
                display_name(algorithm),
                f"{float(hv['mean']):.4f} ± {float(hv['std']):.4f}",
                f"{float(eum['mean']):.1f} ± {float(eum['std']):.1f}",
                f"{float(bad['hv']):.4f}",
                f"{float(bad['eum']):.2f}",
            ]
        )
        previous = env
    return rows


def _quoted_rows(heading: str, columns: int) -> list[list[str]]:
    rows = [
        [c.strip("*_") for c in _cells(line)]
        for line in _section(heading).splitlines()
        if line.startswith("| mo-") or line.startswith("|  |")
    ]
    return [row for row in rows if len(row) == columns]


@pytest.mark.parametrize(
    ("heading", "folder"),
    [
        ("## The swarms on the recommended set-up", "swarm-full-norm"),
        ("## The full-length panel on the recommended set-up", "panel-full-norm"),
    ],
)
def test_the_recommended_set_up_tables_are_the_committed_reports(heading, folder):
    assert _quoted_rows(heading, 6) == worst_run_rows(folder)


def test_the_pgmorl_schedule_set_up_table_is_the_committed_comparison():
    """The OMOPSO-RL+ and PGMORL rows of "Policy set-ups at PGMORL's schedule": each trial's
    EUM, their mean, and the mean HV and policies, from docs/pgmorl-paper-halfcheetah-setups."""
    import json

    folder = DOCS / "pgmorl-paper-halfcheetah-setups"
    runs = _rows(folder / "comparison.csv")
    means = {
        (m["setup"], m["algorithm"]): m
        for m in json.loads((folder / "comparison.json").read_text(encoding="utf-8"))["means"]
    }
    keys = [("paper", "omopso-plus"), ("linear-norm", "omopso-plus"), ("norm", "omopso-plus")]
    keys += [("wide-norm", "omopso-plus"), ("paper", "pgmorl")]
    expected = []
    for setup, algorithm in keys:
        eums = [float(r["eum"]) for r in runs if (r["setup"], r["algorithm"]) == (setup, algorithm)]
        m = means[(setup, algorithm)]
        expected.append(
            [
                ", ".join(f"{e:,.0f}" for e in eums),
                f"{m['eum']:,.0f}",
                f"{m['hv']:.3f}",
                f"{m['cardinality']:.1f}",
            ]
        )
    quoted = [
        _cells(line)[1:]
        for line in _section("## Policy set-ups at PGMORL's schedule").splitlines()
        if line.startswith("| ") and not line.startswith("| set-up") and "---" not in line
    ]
    assert quoted == expected


def test_the_full_length_panel_on_the_recommended_set_up_quotes_its_committed_runs():
    runs = DOCS / "panel-full-norm-study" / "runs"
    if not runs.is_dir():
        pytest.skip("the panel's run folders are not here")
    count = len(list(runs.glob("*/*/trial_*/held_out.csv")))
    heading = "## The full-length panel on the recommended set-up"
    section = " ".join(_section(heading).split())  # lines joined
    assert f"**10 trials of 10**: {count} runs in" in section
    assert f"copies the {count} runs" in section
    assert count == 10 * 24  # 10 trials of 12 algorithms on 2 environments
    report = _rows(DOCS / "panel-full-norm" / "worst_runs.csv")
    assert {int(r["n_trials"]) for r in report} == {10}


# The rows of results.md's ablation table, in order: (set-up of docs/ablation-full-norm, algorithm).
ABLATION_ROWS = [
    ("panel", "omopso-plus"),
    ("mutation", "omopso-plus"),
    ("mutation-rate", "omopso-plus"),
    ("mutated-share", "omopso-plus"),
    ("local-search", "omopso-plus"),
    ("mutation-no-local-search", "omopso-plus"),
    ("panel", "omopso"),
]


def _trial_values(runs: list[dict], key: tuple[str, str, str], name: str) -> list[float]:
    """``name`` of the comparison's runs of (env, set-up, algorithm) ``key``, in trial order."""
    chosen = [r for r in runs if (r["env"], r["setup"], r["algorithm"]) == key]
    return [float(r[name]) for r in sorted(chosen, key=lambda r: int(r["trial"]))]


def ablation_rows() -> list[list[str]]:
    """From docs/ablation-full-norm/comparison.csv: hopper's held-out EUM of each trial, the
    trials collapsed (HV < 0.3 on the comparison's one normalisation), hopper's mean HV, and
    halfcheetah's mean HV and EUM."""
    runs = _rows(DOCS / "ablation-full-norm" / "comparison.csv")
    rows = []
    for setup, algorithm in ABLATION_ROWS:
        eum = _trial_values(runs, ("mo-hopper-v5", setup, algorithm), "eum")
        hv = _trial_values(runs, ("mo-hopper-v5", setup, algorithm), "hv")
        cheetah_hv = _trial_values(runs, ("mo-halfcheetah-v5", setup, algorithm), "hv")
        cheetah_eum = _trial_values(runs, ("mo-halfcheetah-v5", setup, algorithm), "eum")
        rows.append(
            [f"{e:.0f}" for e in eum]
            + [str(sum(h < 0.3 for h in hv)), f"{mean(hv):.3f}"]
            + [f"{mean(cheetah_hv):.3f}", f"{mean(cheetah_eum):.0f}"]
        )
    return rows


def test_the_ablation_table_is_the_committed_comparison():
    quoted = [
        [c.strip("*_") for c in _cells(line)[1:]]
        for line in _section("## OMOPSO-RL+'s additions at full length").splitlines()
        if line.startswith("| ") and len(_cells(line)) == 15 and "---" not in line
    ][1:]  # the header row dropped
    assert quoted == ablation_rows()


def _first_standing(run: Path, energy: float = 700.0) -> str:
    """The first generation whose archive (history_fronts.csv) holds a policy with a training
    energy return of at least ``energy``, or "never"."""
    for row in _rows(run / "history_fronts.csv"):
        if float(row["energy"]) >= energy:
            return row["generation"]
    return "never"


def test_algorithm_md_s_first_standing_generations_are_the_committed_runs():
    """docs/algorithm.md, "Why OMOPSO-RL+ collapses on hopper": its table of the generation at
    which each hopper run's archive first held a standing policy, from the run folders."""
    studies = [("panel-full-norm", "omopso"), ("panel-full-norm", "omopso-plus")] + [
        (f"ablation-full-norm-{name}", "omopso-plus")
        for name in ("mutation", "mutation-rate", "mutated-share", "local-search")
        + ("mutation-no-local-search",)
    ]
    expected = []
    for study, algorithm in studies:
        runs = DOCS / f"{study}-study" / "runs" / "mo-hopper-v5" / algorithm
        if not runs.is_dir():
            pytest.skip("the run folders are not here")
        expected.append([_first_standing(runs / f"trial_{t:02d}") for t in range(10)])
    section = _section("### Why OMOPSO-RL+ collapses on hopper", "algorithm.md")
    quoted = [
        _cells(line)[1:]
        for line in section.splitlines()
        if line.startswith("| OMOPSO-RL") and len(_cells(line)) == 11
    ]
    assert quoted == expected
