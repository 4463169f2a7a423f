"""The study: its file, its jobs and seeds, resume, failures, budgets and both executors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from serial_executor import SerialExecutor
from tiny_study import TINY_STUDY

from omopso_rl import study as study_module
from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.core.seeding import derive_seed
from omopso_rl.jobs import execution
from omopso_rl.jobs import service as jobs
from omopso_rl.jobs.executors import JobFailure, LocalExecutor
from omopso_rl.run.folder import load_run
from omopso_rl.study import build_study, load_study, parse_study, run_study

pytestmark = pytest.mark.slow  # runs studies (kill, resume, Ray)

TINY = TINY_STUDY  # tests/tiny_study.py
RUN_FILES_COMPARED = ("front.csv", "history_fronts.csv")


class NoExecutor(SerialExecutor):
    def map_unordered(self, function, items, started=None, progress=None, lost=None):
        raise AssertionError("a finished study must not run anything")


def write_study(folder: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny study run without interruption, serially in this process."""
    folder = tmp_path_factory.mktemp("reference")
    source = write_study(folder)
    result = run_study(load_study(source), folder / "out", executor=SerialExecutor(), quiet=True)
    assert result.ok and len(result.completed) == 4
    return folder / "out"


def assert_same_runs(first: Path, second: Path) -> None:
    runs = sorted(p.relative_to(first) for p in (first / "runs").glob("*/*/trial_*"))
    assert len(runs) == 4
    assert runs == sorted(p.relative_to(second) for p in (second / "runs").glob("*/*/trial_*"))
    for run in runs:
        for name in RUN_FILES_COMPARED:
            assert (first / run / name).read_bytes() == (second / run / name).read_bytes(), run
        a, b = load_run(first / run), load_run(second / run)
        np.testing.assert_array_equal(a.weights, b.weights)
        for column in ("evaluations", "episodes", "steps", "front_size"):
            np.testing.assert_array_equal(a.history[column], b.history[column])
        ca, cb = dict(a.config), dict(b.config)
        assert ca == cb


# --------------------------------------------------------------------------------------------
# The study file


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("[run]", "[runs]"), "unknown section [runs]"),
        (("pop_size = 6", "popsize = 6"), "unknown key run.popsize"),
        (("pop_size = 6", 'pop_size = "6"'), "run.pop_size must be an integer"),
        (("trials = 2", "trials = true"), "study.trials must be an integer"),
        (("generations = 3", "generations = 1.5"), "run.generations must be an integer"),
        (('"mo-swimmer-v5"', '"mo-swimer-v5"'), "unknown environment id 'mo-swimer-v5'"),
        (('"moead"', '"moea"'), "unknown algorithm 'moea'"),
        (("seed = 11\n", ""), "[study] needs 'seed'"),
        (("episodes = 1", "episodes = 0"), "episodes must be at least 1"),
        (("[run]", "[algorithm_options.nsga2]\nbogus = 1\n[run]"), "unknown option 'bogus'"),
        (("[run]", "[run"), "not valid TOML"),
    ],
)
def test_bad_study_files_are_one_line_user_errors(tmp_path, edit, message):
    source = write_study(tmp_path, TINY.replace(*edit))
    with pytest.raises(UserError) as caught:
        load_study(source)
    text = str(caught.value)
    assert message in text
    assert "\n" not in text
    assert str(source) in text


def test_overrides_replace_the_file_settings(tmp_path):
    source = write_study(tmp_path)
    study = load_study(
        source,
        {"environments": ["deep-sea-treasure-v0"], "trials": 3, "generations": None, "workers": 2},
    )
    assert study.environments == ("deep-sea-treasure-v0",)
    assert (study.trials, study.generations, study.workers) == (3, 3, 2)
    with pytest.raises(UserError, match="unknown algorithm"):
        load_study(source, {"algorithms": ["nsga2", "pso"]})


def _omopso_available() -> bool:
    try:
        from omopso_rl.algorithms.omopso import algorithm as omopso

        return hasattr(omopso, "make_omopso")
    except ImportError:
        return False


def test_paper_and_quick_studies_load():
    root = Path(__file__).resolve().parents[2] / "studies"
    paper_tables = parse_study((root / "paper.toml").read_text())
    assert paper_tables["study"]["algorithms"] == ["omopso", "nsga2", "nsga3", "moead", "smsemoa"]
    # until OMOPSO-RL is importable, check the rest of the files without it
    overrides = (
        None if _omopso_available() else {"algorithms": ["nsga2", "nsga3", "moead", "smsemoa"]}
    )
    paper = load_study(root / "paper.toml", overrides)
    assert len(paper.environments) == 7 and paper.trials == 30
    assert (paper.pop_size, paper.generations, paper.episodes, paper.hidden) == (
        20,
        100,
        5,
        (4, 4, 4),
    )
    assert len(paper.jobs()) == 7 * len(paper.algorithms) * 30
    quick = load_study(root / "quick.toml", overrides)
    assert len(quick.jobs()) < len(paper.jobs())


def test_confirmation_study_repeats_the_bench_budgets_on_fresh_seeds():
    # studies/confirm.toml re-tests the two OMOPSO variants of studies/bench.toml: the same
    # run settings and environments, more trials, and no job seed shared with the bench study.
    root = Path(__file__).resolve().parents[2] / "studies"
    bench, confirm = load_study(root / "bench.toml"), load_study(root / "confirm.toml")
    same = ("environments", "pop_size", "generations", "episodes", "max_episode_steps", "hidden")
    assert all(getattr(bench, key) == getattr(confirm, key) for key in same)
    assert bench.held_out_episodes == confirm.held_out_episodes
    assert set(confirm.algorithms) == {"omopso", "omopso-plus"} <= set(bench.algorithms)
    assert confirm.trials > bench.trials
    assert not {j.seed for j in bench.jobs()} & {j.seed for j in confirm.jobs()}


def test_longer_study_doubles_only_the_generations_on_seeds_of_its_own():
    # studies/longer.toml asks whether the two OMOPSO variants' ordering changes with the
    # budget: the bench study's settings but for twice the generations, and no job seed shared
    # with the bench or the confirmation study.
    root = Path(__file__).resolve().parents[2] / "studies"
    bench, confirm, longer = (
        load_study(root / f"{n}.toml") for n in ("bench", "confirm", "longer")
    )
    same = ("environments", "pop_size", "episodes", "max_episode_steps", "hidden")
    assert all(getattr(bench, key) == getattr(longer, key) for key in same)
    assert longer.generations == 2 * bench.generations
    assert set(longer.algorithms) == set(confirm.algorithms)
    seeds = {j.seed for j in longer.jobs()}
    assert not seeds & ({j.seed for j in bench.jobs()} | {j.seed for j in confirm.jobs()})


def test_paired_study_repeats_the_confirmation_study_paired_on_seeds_of_its_own():
    # studies/paired.toml measures what pairing buys: the confirmation study's settings and
    # algorithms as a paired study, and no job or trial seed shared with the bench, the
    # confirmation or the longer study.
    root = Path(__file__).resolve().parents[2] / "studies"
    bench, confirm, longer, paired = (
        load_study(root / f"{n}.toml") for n in ("bench", "confirm", "longer", "paired")
    )
    same = ("environments", "algorithms", "pop_size", "generations", "episodes")
    same += ("max_episode_steps", "hidden", "held_out_episodes", "trials")
    assert all(getattr(confirm, key) == getattr(paired, key) for key in same)
    assert paired.paired and not (bench.paired or confirm.paired or longer.paired)
    jobs = paired.jobs()
    seeds = {j.seed for j in jobs} | {j.trial_seed for j in jobs}
    assert len(seeds) == len(jobs) + len(jobs) // len(paired.algorithms)
    others = {j.seed for study in (bench, confirm, longer) for j in study.jobs()}
    assert not seeds & others


@pytest.mark.morl  # a study file naming pgmorl loads only with the extra installed
@pytest.mark.parametrize(
    "name, steps, warmup, iterations",
    [("swimmer", 2_700_000, 40, 10), ("halfcheetah", 5_100_000, 80, 20)],
)
def test_pgmorl_paper_studies_give_pgmorl_its_authors_schedule_at_equal_steps(
    name, steps, warmup, iterations
):
    # studies/pgmorl-paper-*.toml (docs/pgmorl.md): PGMORL's authors' warm-up and generation
    # length, not scaled, and every other algorithm at the steps PGMORL's budget is.
    from omopso_rl.algorithms import pgmorl_budget

    study = load_study(
        Path(__file__).resolve().parents[2] / "studies" / f"pgmorl-paper-{name}.toml"
    )
    assert {"pgmorl", "omopso", "omopso-plus", "nsga2", "agemoea2"} <= set(study.algorithms)
    assert study.max_episode_steps == 1000 and study.trials == 5
    for job in study.jobs():
        spec = study.spec(job)
        if job.algorithm == "pgmorl":
            schedule = pgmorl_budget.schedule_for(spec)
            assert (schedule.warmup_iterations, schedule.evolutionary_iterations) == (
                warmup,
                iterations,
            )
            assert pgmorl_budget.budget(spec) == steps
            assert schedule.total_steps(1000, spec.episodes) <= steps
        else:
            assert spec.pop_size * (spec.generations + 1) * spec.episodes * 1000 == steps


def test_jobs_and_their_seeds(tmp_path):
    study = load_study(
        write_study(tmp_path), {"environments": ["mo-swimmer-v5", "deep-sea-treasure-v0"]}
    )
    jobs = study.jobs()
    assert len(jobs) == 2 * 2 * 2
    assert len({(j.env_id, j.algorithm, j.trial) for j in jobs}) == len(jobs)
    assert len({j.seed for j in jobs}) == len(jobs)
    for job in jobs:
        assert job.seed == derive_seed(11, job.env_id, job.algorithm, job.trial)
        spec = study.spec(job)
        assert (spec.seed, spec.trial, spec.workers) == (job.seed, job.trial, 1)
    # a job's seed depends on its identity only, not on what else the study runs
    alone = load_study(write_study(tmp_path), {"algorithms": ["moead"]}).jobs()
    assert {(j.env_id, j.trial): j.seed for j in alone} == {
        (j.env_id, j.trial): j.seed
        for j in jobs
        if j.algorithm == "moead" and j.env_id == "mo-swimmer-v5"
    }


def test_identity_ignores_execution_and_refuses_other_settings(tmp_path):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    study_module.open_folder(load_study(source), out, str(source))
    # workers and executor change no result: the folder accepts them
    study_module.open_folder(load_study(source, {"workers": 7, "executor": "ray"}), out)
    for overrides, key in (({"generations": 5}, "generations"), ({"trials": 1}, "trials")):
        with pytest.raises(UserError, match=f"other settings \\({key}: "):
            study_module.open_folder(load_study(source, overrides), out)
    other = write_study(tmp_path, TINY.replace("seed = 11", "seed = 12"), "other.toml")
    with pytest.raises(UserError, match="seed: 12 here, 11 there"):
        study_module.open_folder(load_study(other), out)
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    with pytest.raises(UserError, match="not empty"):
        study_module.open_folder(load_study(source), stranger)


# --------------------------------------------------------------------------------------------
# Running, resuming, failing


def test_run_folders_budgets_and_a_finished_study(reference, tmp_path, capsys):
    for job in load_study(write_study(tmp_path)).jobs():
        record = load_run(job.folder(reference))
        assert record.config["seed"] == job.seed and record.config["trial"] == job.trial
        assert record.config["workers"] == 1
        assert record.config["study"] == {"name": "tiny", "seed": 11, "job_seed": job.seed}
    with open(reference / "budgets.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4 and {r["algorithm"] for r in rows} == {"nsga2", "moead"}
    # equal budgets: (generations + 1) x pop_size evaluations, one episode each, for all
    assert {(int(r["evaluations"]), int(r["episodes"])) for r in rows} == {(24, 24)}
    assert all(int(r["steps"]) <= 24 * 100 for r in rows)
    before = {p: p.stat().st_mtime_ns for p in (reference / "runs").rglob("*") if p.is_file()}
    result = run_study(load_study(write_study(tmp_path)), reference, executor=NoExecutor())
    assert result.completed == [] and result.already_done == 4 and result.ok
    after = {p: p.stat().st_mtime_ns for p in (reference / "runs").rglob("*") if p.is_file()}
    assert before == after


def test_a_failing_job_is_reported_and_the_others_finish(tmp_path, monkeypatch, capsys):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    real_run = jobs.run_spec

    def flaky(spec, **keywords):
        if spec.algorithm == "moead" and spec.trial == 1:
            raise RuntimeError("simulated crash\nsecond line")
        return real_run(spec, **keywords)

    monkeypatch.setattr(jobs, "run_spec", flaky)
    monkeypatch.setattr(execution, "make_executor", lambda *a, **k: SerialExecutor())
    code = main(["study", str(source), "--out", str(out), "--quiet"])
    assert code == 1
    failures = json.loads((out / "failures.json").read_text())
    assert [(f["algorithm"], f["trial"]) for f in failures] == [("moead", 1)]
    assert failures[0]["error"] == "RuntimeError: simulated crash"
    assert "simulated crash" in capsys.readouterr().err
    assert len(list((out / "runs").glob("*/*/trial_*"))) == 3
    # fixed: the same command runs only the failed job, and the failure report goes away
    monkeypatch.setattr(jobs, "run_spec", real_run)
    executor = SerialExecutor()
    monkeypatch.setattr(execution, "make_executor", lambda *a, **k: executor)
    assert main(["study", str(source), "--out", str(out), "--quiet"]) == 0
    assert executor.calls == 1
    assert not (out / "failures.json").exists()
    assert main(["study", str(source), "--out", str(out), "--quiet"]) == 0
    assert "is complete: 4 runs, nothing to do" in capsys.readouterr().out


def _crash_on_two(value: int) -> int:
    if value == 2:
        os._exit(3)
    if value == 3:
        raise ValueError("three is bad")
    return value * value


def test_local_executor_survives_a_worker_crash():
    with LocalExecutor(1) as executor:
        outcomes = dict(executor.map_unordered(_crash_on_two, [1, 2, 3, 4]))
    assert outcomes[1] == 1 and outcomes[4] == 16
    assert isinstance(outcomes[2], JobFailure) and "worker process died" in outcomes[2].error
    assert isinstance(outcomes[3], JobFailure) and outcomes[3].error == "ValueError: three is bad"


def test_two_local_workers_give_the_reference_results(reference, tmp_path):
    source = write_study(tmp_path)
    result = run_study(load_study(source), tmp_path / "out", executor=LocalExecutor(2), quiet=True)
    assert result.ok
    assert_same_runs(reference, tmp_path / "out")


def test_ray_gives_the_reference_results(reference, tmp_path):
    pytest.importorskip("ray")
    source = write_study(tmp_path)
    result = run_study(
        load_study(source, {"executor": "ray", "workers": 2}), tmp_path / "out", quiet=True
    )
    assert result.ok
    assert_same_runs(reference, tmp_path / "out")


def test_more_trials_extend_a_study_to_the_results_of_a_fresh_one(reference, tmp_path):
    # A folder started with 1 trial, then given 2: only the missing trial runs, and the folder
    # ends identical to the study run with 2 trials from scratch (each trial has its own seeds).
    source = write_study(tmp_path)
    out = tmp_path / "out"
    first = run_study(load_study(source, {"trials": 1}), out, executor=SerialExecutor(), quiet=True)
    assert first.ok and len(first.completed) == 2
    grown = run_study(load_study(source), out, executor=SerialExecutor(), quiet=True)
    assert grown.ok and len(grown.completed) == 2  # the two jobs of trial 1, nothing else
    assert_same_runs(reference, out)
    stored = json.loads((out / "study.json").read_text())
    assert stored["identity"]["trials"] == 2 and stored["grown"][0]["trials"] == [1, 2]
    # Fewer trials, or more trials with another setting, are refused as before.
    with pytest.raises(UserError, match="other settings \\(trials: 1 here, 2 there"):
        study_module.open_folder(load_study(source, {"trials": 1}), out)
    with pytest.raises(UserError, match="other settings"):
        study_module.open_folder(load_study(source, {"trials": 3, "generations": 5}), out)


def _start(source: Path, out: Path) -> subprocess.Popen:
    command = [sys.executable, "-m", "omopso_rl.cli", "study", str(source), "--out", str(out)]
    return subprocess.Popen(
        [*command, "--workers", "1", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def _runs(out: Path) -> list[Path]:
    return [p for p in (out / "runs").glob("*/*/trial_*")] if (out / "runs").is_dir() else []


def _wait_for_runs(process: subprocess.Popen, out: Path, count: int) -> None:
    deadline = time.monotonic() + 60
    while len(_runs(out)) < count:
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline
        time.sleep(0.02)


def _group_gone(group: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_stopped_and_killed_study_resumes_to_the_same_results(reference, tmp_path):
    source = write_study(tmp_path)
    out = tmp_path / "out"
    # SIGTERM to the driver alone: it stops, and takes its workers with it
    process = _start(source, out)
    _wait_for_runs(process, out, 1)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=30) != 0
    assert _group_gone(process.pid), "a worker outlived its driver"
    after_term = len(_runs(out))
    assert 1 <= after_term < 4
    # SIGKILL of the whole group while the next job runs, plus a half-written run left over
    process = _start(source, out)
    _wait_for_runs(process, out, after_term + 1)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert len(_runs(out)) < 4
    leftover = out / "runs" / "mo-swimmer-v5" / "moead" / ".trial_01.partial-test"
    leftover.mkdir(parents=True, exist_ok=True)
    (leftover / "config.json").write_text("{")
    done = {p: (p / "config.json").stat().st_mtime_ns for p in _runs(out)}
    # resume: only what is missing runs, finished runs are left as they are
    executor = SerialExecutor()
    assert run_study(load_study(source), out, executor=executor, quiet=True).ok
    assert executor.calls == 4 - len(done)
    assert not leftover.exists()
    assert {p: (p / "config.json").stat().st_mtime_ns for p in done} == done
    assert_same_runs(reference, out)


def test_budget_table_shows_every_algorithm(reference, tmp_path):
    rows = study_module.budgets(load_study(write_study(tmp_path)), reference)
    table = study_module.budget_table(rows)
    lines = table.splitlines()
    assert lines[0].split()[:4] == ["env", "algorithm", "trials", "evaluations"]
    assert {line.split()[1] for line in lines[1:]} == {"nsga2", "moead"}
    assert all(line.split()[3] == "24" for line in lines[1:])


def test_study_parse_rejects_unknown_execution_keys():
    with pytest.raises(UserError, match="unknown key execution.cores"):
        parse_study("[execution]\ncores = 2\n", "x.toml")
    with pytest.raises(UserError, match="unknown executor"):
        build_study(parse_study(TINY + "\n[execution]\nexecutor = 'slurm'\n"), "x.toml")
