"""Paired studies: the algorithms of a trial share their first population, their episodes and
their held-out episodes, and nothing else; unpaired studies keep their seeds."""

from __future__ import annotations

import csv
import hashlib
import importlib.util
import json
import os
import signal
import textwrap
from pathlib import Path

import moocore
import numpy as np
import pytest
from pymoo.core.algorithm import Algorithm
from serial_executor import SerialExecutor
from test_study import _group_gone, _runs, _start, _wait_for_runs, assert_same_runs

from omopso_rl import study as study_module
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.analysis.summary import rank_sum, signed_rank
from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.core.seeding import call_seed, derive_seed, evaluation_seed
from omopso_rl.core.testproblems import TestProblem
from omopso_rl.evaluation import problem as problem_module
from omopso_rl.jobs.executors import LocalExecutor
from omopso_rl.run.folder import load_run
from omopso_rl.run.held_out import add_held_out, reset_seeds, training_reset_seeds
from omopso_rl.run.paired_trials import initial_population, start_from, trial_seed
from omopso_rl.run.runner import RunSpec, run
from omopso_rl.study import load_study, run_study

pytestmark = pytest.mark.slow  # runs paired studies

SAMPLING_ALGORITHMS = ("omopso", "omopso-plus", "nsga2", "nsga3", "moead", "smsemoa")

# A paired study small enough for the tests: 2 algorithms x 2 trials. MOEA/D makes one
# evaluation call per offspring, OMOPSO-RL one per generation: their call counts differ.
PAIRED = """
[study]
name = "paired"
seed = 31
paired = true
environments = ["mo-swimmer-v5"]
algorithms = ["omopso", "moead"]
trials = 2

[run]
pop_size = 4
generations = 2
episodes = 1
max_episode_steps = 20
held_out_episodes = 2
"""


def write(folder: Path, text: str = PAIRED, name: str = "paired.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def paired_reference(tmp_path_factory):
    """The tiny paired study, serially in this process."""
    folder = tmp_path_factory.mktemp("paired")
    result = run_study(load_study(write(folder)), folder / "out", executor=SerialExecutor())
    assert result.ok and len(result.completed) == 4
    return folder / "out"


@pytest.fixture(scope="module")
def unpaired_reference(tmp_path_factory):
    """The same tiny study, unpaired."""
    folder = tmp_path_factory.mktemp("unpaired")
    source = write(folder, PAIRED.replace("paired = true", "paired = false"))
    result = run_study(load_study(source), folder / "out", executor=SerialExecutor(), quiet=True)
    assert result.ok
    return folder / "out"


class Recorder:
    """Every evaluation call's policies and seed (wrapping the real evaluation)."""

    def __init__(self, monkeypatch) -> None:
        self.calls: list[tuple[np.ndarray, int]] = []
        real = problem_module.evaluate

        def evaluate(settings, X, seed):
            self.calls.append((np.array(X, copy=True), int(seed)))
            return real(settings, X, seed)

        monkeypatch.setattr(problem_module, "evaluate", evaluate)

    def take(self) -> list[tuple[np.ndarray, int]]:
        calls, self.calls = self.calls, []
        return calls


def test_unpaired_runs_keep_their_first_population_and_held_out_seed(monkeypatch):
    # Pinned on the code before paired studies existed: an unpaired run's initial population
    # (its algorithm's own uniform draw) and held-out seed are what they were.
    first = {}
    real = TestProblem._evaluate

    def record(self, X, out, *args, **kwargs):
        first.setdefault("X", np.array(X, copy=True))
        return real(self, X, out, *args, **kwargs)

    monkeypatch.setattr(TestProblem, "_evaluate", record)
    for name in SAMPLING_ALGORITHMS:
        first.clear()
        run(RunSpec(env_id="zdt1", algorithm=name, pop_size=6, generations=0, seed=123))
        digest = hashlib.sha256(np.ascontiguousarray(first["X"]).tobytes()).hexdigest()
        assert digest == "c114e0006e2eb6897bb0a2a6f1eb5154a87f2a58e520293a24510fd7155ad75e", name
    record = run(
        RunSpec(
            env_id="stub-continuous-v0",
            algorithm="nsga2",
            pop_size=4,
            generations=1,
            episodes=2,
            max_episode_steps=5,
            seed=77,
            held_out_episodes=3,
        )
    )
    assert record.config["held_out"]["seed"] == 3670327445
    assert "paired" not in record.config and "trial_seed" not in record.config


def _paired_spec(env_id: str, name: str, trial: int = 0, **changes) -> RunSpec:
    """The job of ``name`` in trial ``trial`` of a paired study with seed 5."""
    settings = dict(pop_size=6, generations=2, episodes=1, max_episode_steps=20)
    settings.update(changes)
    return RunSpec(
        env_id=env_id,
        algorithm=name,
        seed=derive_seed(5, env_id, name, trial),
        trial=trial,
        trial_seed=trial_seed(5, env_id, trial),
        **settings,
    )


def test_generation_zero_is_shared_on_a_test_problem_and_later_generations_differ(monkeypatch):
    calls: dict[str, list[np.ndarray]] = {}
    real = TestProblem._evaluate

    def record(self, X, out, *args, **kwargs):
        calls.setdefault(self.name, []).append(np.array(X, copy=True))
        return real(self, X, out, *args, **kwargs)

    monkeypatch.setattr(TestProblem, "_evaluate", record)
    records = {}
    for name in SAMPLING_ALGORITHMS:
        calls.clear()
        records[name] = run(_paired_spec("zdt1", name))
        records[name].calls = list(calls.values())[0]
    spec = _paired_spec("zdt1", "nsga2")
    problem = TestProblem("zdt1")
    expected = initial_population(spec.trial_seed, 6, problem.xl, problem.xu)
    hv = {}
    for name, record in records.items():
        np.testing.assert_array_equal(record.calls[0], expected)
        assert record.config["paired"] == {
            "trial_seed": spec.trial_seed,
            "initial_population": "shared",
        }
        # minimised ZDT1 objectives, f1 <= 1 and f2 <= 10 in the bounds
        hv[name] = moocore.hypervolume(record.history_fronts[0], ref=[1.1, 11.0])
    # NSGA-III's answer is its niche-preserving survivors, a subset of that shared front
    nsga3 = hv.pop("nsga3")
    assert len(set(hv.values())) == 1 and nsga3 <= hv["nsga2"]
    shared = {tuple(row) for row in records["nsga2"].history_fronts[0]}
    assert {tuple(row) for row in records["nsga3"].history_fronts[0]} <= shared
    # the algorithms' own draws stay their own: the second call's candidates differ
    seconds = [r.calls[1] for r in records.values()]
    for a in range(len(seconds)):
        for b in range(a + 1, len(seconds)):
            assert seconds[a].shape != seconds[b].shape or not np.array_equal(
                seconds[a], seconds[b]
            )
    # another trial starts elsewhere
    other = _paired_spec("zdt1", "nsga2", trial=1)
    assert not np.array_equal(
        initial_population(other.trial_seed, 6, problem.xl, problem.xu), expected
    )


def test_an_algorithm_that_samples_no_bounds_keeps_its_own_start():
    # pymoo's bare Algorithm stands for one whose start is no sample of the bounds (a mean and
    # a step size): without a start_from hook nothing is handed to it
    X = initial_population(1, 4, np.zeros(3), np.ones(3))
    assert not start_from(Algorithm(), X)
    assert X.shape == (4, 3) and np.all((X >= 0) & (X < 1))
    algorithm = make_algorithm("omopso", 4, 2)
    assert start_from(algorithm, X)
    np.testing.assert_array_equal(algorithm.initial_positions, X)


def test_a_paired_mujoco_trial_shares_policies_episodes_and_held_out_episodes(monkeypatch):
    recorder = Recorder(monkeypatch)
    records, calls = {}, {}
    for name in ("omopso", "omopso-plus", "nsga2", "moead"):
        records[name] = run(_paired_spec("mo-swimmer-v5", name, held_out_episodes=2))
        calls[name] = recorder.take()
    spec = _paired_spec("mo-swimmer-v5", "omopso")
    problem_seed = evaluation_seed(spec.trial_seed)
    first_X = calls["omopso"][0][0]
    for name, record in records.items():
        # the same policies on the same episodes: the same generation-0 front
        np.testing.assert_array_equal(calls[name][0][0], first_X)
        np.testing.assert_array_equal(record.history_fronts[0], records["omopso"].history_fronts[0])
        # call n of every algorithm has the seed of call n
        seeds = [seed for _, seed in calls[name]]
        assert seeds == [call_seed(problem_seed, k) for k in range(len(seeds))]
        assert record.config["paired"]["initial_population"] == "shared"
    # MOEA/D evaluates one offspring per call: more calls than the others, the same sequence
    assert len(calls["moead"]) > len(calls["omopso"]) == 3
    # later generations differ
    assert not np.array_equal(calls["omopso"][1][0], calls["nsga2"][1][0])
    assert not np.array_equal(records["omopso"].front, records["omopso-plus"].front)
    # held-out: one seed for the trial, disjoint from every training episode of every algorithm
    held_out = {r.config["held_out"]["seed"] for r in records.values()}
    assert len(held_out) == 1
    used = set()
    for record in records.values():
        used |= training_reset_seeds(spec.trial_seed, record.config["evaluation_calls"], 1)
    assert used.isdisjoint(reset_seeds(held_out.pop(), 2))
    assert {r.config["paired"]["avoided_calls"] for r in records.values()} == {(2 + 1) * 6}


@pytest.mark.morl
def test_a_paired_pgmorl_run_shares_episodes_and_held_out_episodes(monkeypatch):
    from test_pgmorl import RUN_OPTIONS

    from omopso_rl.algorithms import pgmorl

    seeds = []
    real = pgmorl.evaluate

    def evaluate(settings, X, seed):
        seeds.append(int(seed))
        return real(settings, X, seed)

    monkeypatch.setattr(pgmorl, "evaluate", evaluate)
    settings = dict(pop_size=10, generations=4, held_out_episodes=2)
    spec = _paired_spec("mo-swimmer-v5", "pgmorl", algorithm_options=dict(RUN_OPTIONS), **settings)
    record = run(spec)
    problem_seed = evaluation_seed(spec.trial_seed)
    assert seeds == [call_seed(problem_seed, k) for k in range(len(seeds))]
    assert record.config["paired"]["initial_population"] == "own"  # its own networks
    omopso = run(_paired_spec("mo-swimmer-v5", "omopso", **settings))
    assert record.config["held_out"]["seed"] == omopso.config["held_out"]["seed"]


def test_paired_study_jobs_identity_and_records(paired_reference, tmp_path):
    study = load_study(write(tmp_path))
    for job in study.jobs():
        assert job.seed == derive_seed(31, job.env_id, job.algorithm, job.trial)
        assert job.trial_seed == trial_seed(31, job.env_id, job.trial)
        record = load_run(job.folder(paired_reference))
        assert record.config["seed"] == job.seed
        assert record.config["paired"]["trial_seed"] == job.trial_seed
        assert record.config["study"] == {
            "name": "paired",
            "seed": 31,
            "job_seed": job.seed,
            "paired": True,
            "trial_seed": job.trial_seed,
        }
    identity = json.loads((paired_reference / "study.json").read_text())["identity"]
    assert identity["paired"] is True
    unpaired = load_study(write(tmp_path, PAIRED.replace("paired = true", "paired = false")))
    assert "paired" not in unpaired.identity()
    assert all(j.trial_seed is None for j in unpaired.jobs())
    assert [j.seed for j in unpaired.jobs()] == [j.seed for j in study.jobs()]
    # a paired study is another folder identity: neither resumes the other's folder
    with pytest.raises(UserError, match="other settings \\(paired"):
        study_module.open_folder(unpaired, paired_reference)
    other = tmp_path / "unpaired"
    study_module.open_folder(unpaired, other)
    with pytest.raises(UserError, match="other settings \\(paired"):
        study_module.open_folder(study, other)
    with pytest.raises(UserError, match="study.paired must be true or false"):
        load_study(write(tmp_path, PAIRED.replace("paired = true", "paired = 1")))


def test_held_out_added_later_to_a_paired_run_is_the_trial_s(paired_reference, tmp_path):
    import shutil

    seeds = set()
    for name in ("omopso", "moead"):
        copy = tmp_path / name
        shutil.copytree(paired_reference / "runs" / "mo-swimmer-v5" / name / "trial_00", copy)
        before = load_run(copy).config["held_out"]
        assert add_held_out(copy, episodes=3, force=True)
        assert add_held_out(copy, episodes=2, force=True)
        after = load_run(copy).config["held_out"]
        assert after == before  # the run's own entry, recomputed from its paired entry
        seeds.add(after["seed"])
    assert len(seeds) == 1


def test_two_local_workers_give_the_paired_reference(paired_reference, tmp_path):
    out = tmp_path / "out"
    result = run_study(load_study(write(tmp_path)), out, executor=LocalExecutor(2), quiet=True)
    assert result.ok
    assert_same_runs(paired_reference, out)


def test_ray_gives_the_paired_reference(paired_reference, tmp_path):
    pytest.importorskip("ray")
    study = load_study(write(tmp_path), {"executor": "ray", "workers": 2})
    assert run_study(study, tmp_path / "out", quiet=True).ok
    assert_same_runs(paired_reference, tmp_path / "out")


def test_a_killed_paired_study_resumes_to_the_same_results(paired_reference, tmp_path):
    source = write(tmp_path)
    out = tmp_path / "out"
    process = _start(source, out)
    _wait_for_runs(process, out, 1)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert _group_gone(process.pid)
    done = len(_runs(out))
    assert 1 <= done <= 4
    executor = SerialExecutor()
    assert run_study(load_study(source), out, executor=executor, quiet=True).ok
    assert executor.calls == 4 - done
    assert_same_runs(paired_reference, out)


def _final_hv(report: Path) -> dict[tuple[str, str], float]:
    with open(report / "final_indicators.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {(r["algorithm"], r["trial"]): float(r["value"]) for r in rows if r["indicator"] == "hv"}


def _table(report: Path) -> list[dict]:
    with open(report / "table.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_report_of_a_paired_study_shows_the_signed_rank_test(paired_reference, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(paired_reference), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["paired"] is True and summary["test"] == "signed-rank"
    hv = _final_hv(out)
    reference = [hv[("omopso", t)] for t in ("0", "1")]
    other = [hv[("moead", t)] for t in ("0", "1")]
    expected = signed_rank(reference, other, higher_is_better=True)
    row = next(r for r in _table(out) if r["algorithm"] == "moead" and r["indicator"] == "hv")
    assert row["test"] == "signed-rank"
    assert float(row["p_value"]) == expected["p_value"]
    assert float(row["paired_effect_row"]) == pytest.approx(1.0 - expected["paired_effect"])
    cell = summary["hv"]["cells"]["mo-swimmer-v5"]["moead"]
    assert cell["paired_effect"] == expected["paired_effect"]
    assert "signed-rank" in (out / "index.html").read_text()
    assert "signed-rank" in (out / "table.md").read_text()
    # the rank-sum test stays available, and the page says which test it shows
    unpaired_out = tmp_path / "rank-sum"
    command = ["report", str(paired_reference), "--out", str(unpaired_out), "--test", "rank-sum"]
    assert main(command) == 0
    row = next(
        r for r in _table(unpaired_out) if r["algorithm"] == "moead" and r["indicator"] == "hv"
    )
    assert row["test"] == "rank-sum"
    assert float(row["p_value"]) == rank_sum(reference, other, True)["p_value"]
    assert "rank-sum test, unpaired" in (unpaired_out / "index.html").read_text()


def test_the_signed_rank_test_of_an_unpaired_study_is_refused(unpaired_reference, tmp_path, capsys):
    folder = unpaired_reference
    out = tmp_path / "report"
    assert main(["report", str(folder), "--out", str(out), "--test", "signed-rank"]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs a paired study" in err and "\n" not in err
    assert not out.exists()
    # by default an unpaired study's report is the rank-sum report it always was
    assert main(["report", str(folder), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "paired" not in summary and "test" not in summary
    assert "test" not in _table(out)[0] and "paired_effect_row" not in _table(out)[0]


def _benchmark():
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "pairing_power.py"
    spec = importlib.util.spec_from_file_location("pairing_power", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pairing_power_benchmark_on_tiny_studies(paired_reference, unpaired_reference, capsys):
    power = _benchmark()
    folders = {"paired": paired_reference, "unpaired": unpaired_reference}
    values = power.final_hv(folders, "held-out")
    assert len(values) == 2 * 2 * 2  # designs x algorithms x trials
    assert all(0 <= v <= 1.1**2 for v in values.values())
    (row,) = power.power_rows(values, "omopso", "moead", trials=2)
    for design, test in (("paired", signed_rank), ("unpaired", rank_sum)):
        ours = [values[(design, "mo-swimmer-v5", "omopso", t)] for t in ("0", "1")]
        theirs = [values[(design, "mo-swimmer-v5", "moead", t)] for t in ("0", "1")]
        difference = np.subtract(ours, theirs)
        assert row[f"{design}_trials"] == 2
        assert row[f"{design}_sd"] == pytest.approx(abs(difference[0] - difference[1]) / 2**0.5)
        assert row[f"{design}_p"] == test(ours, theirs, True)["p_value"]
    (first,) = power.power_rows(values, "omopso", "moead", trials=1)
    assert first["paired_trials"] == 1 and first["paired_sd"] is None and first["paired_p"] is None
    command = [str(paired_reference), str(unpaired_reference), "--other", "moead"]
    assert power.main([*command, "--trials", "1", "2"]) == 0
    out = capsys.readouterr().out
    assert "1 trials |" in out and "2 trials |" in out and out.count("significant (p < 0.05)") == 2
    # the first folder must be the paired one
    assert power.main([str(unpaired_reference), str(paired_reference)]) == 2
    assert "not a paired study" in capsys.readouterr().err


def test_pairing_power_reads_an_unpaired_report_and_gives_scale_free_ratios(
    paired_reference, unpaired_reference, tmp_path, capsys
):
    power = _benchmark()
    report = tmp_path / "report"
    assert main(["report", str(unpaired_reference), "--out", str(report)]) == 0
    values = power.csv_hv(report / "final_indicators.csv", "unpaired")
    assert len(values) == 2 * 2 and all(k[0] == "unpaired" for k in values)
    values.update(power.final_hv({"paired": paired_reference}, "held-out"))
    (row,) = power.power_rows(values, "omopso", "moead", trials=2)
    for design in ("paired", "unpaired"):
        ours = np.array([values[(design, "mo-swimmer-v5", "omopso", t)] for t in ("0", "1")])
        theirs = np.array([values[(design, "mo-swimmer-v5", "moead", t)] for t in ("0", "1")])
        independent = np.sqrt(ours.var(ddof=1) + theirs.var(ddof=1))
        assert row[f"{design}_independent_sd"] == pytest.approx(independent)
        assert row[f"{design}_ratio"] == pytest.approx(row[f"{design}_sd"] / independent)
    command = [str(paired_reference), str(report / "final_indicators.csv"), "--other", "moead"]
    assert power.main([*command, "--trials", "2"]) == 0
    assert "independent SD" in capsys.readouterr().out
    assert power.main([str(paired_reference), str(tmp_path / "report" / "table.md")]) == 2
    assert "not a report's final_indicators.csv" in capsys.readouterr().err


def test_pairing_power_per_generation_is_zero_where_the_start_is_shared(paired_reference, tmp_path):
    power = _benchmark()
    report = tmp_path / "report"
    assert main(["report", str(paired_reference), "--out", str(report)]) == 0
    ratios = power.generation_ratios(report / "indicators.csv", "omopso", "moead", [0, 1])
    assert ratios[0]["mo-swimmer-v5"] in (0.0, None)  # the same front in both trials' start
    assert set(ratios) == {0, 1}
