"""The policy set-ups (docs/algorithm.md, "Policy set-ups") through whole runs, studies and
commands: every population algorithm, run, evaluate in a fresh process, held-out, render,
report, a paired study on the local pool and Ray, resume after SIGKILL, folders written
before the set-ups, bad values in one line, and the measurement study's files."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor
from test_study import _runs, _start, _wait_for_runs, assert_same_runs, write_study

from omopso_rl.algorithms.registry import ALGORITHMS
from omopso_rl.cli import main
from omopso_rl.core.run_settings import DEFAULTS
from omopso_rl.evaluation import evaluate
from omopso_rl.jobs.executors import LocalExecutor
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.render import Rendering, render_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.study import load_study, run_study

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--hidden", "0"], ["hidden must be a list of positive integers"]),
        (["--obs-std-floor", "-1"], ["obs_std_floor must be a number in [0, inf]"]),
        (["--env", "mo-halfcheetah-v5", "--alive-shift", "1"], ["carry no healthy reward"]),
        (["--observation-filter", "zscore"], ["unknown observation_filter 'zscore'"]),
        (
            ["--algorithm", "pgmorl", "--observation-filter", "mean-std"],
            ["observation_filter and alive_shift do not apply"],
        ),
    ],
)
def test_bad_values_are_one_line_and_exit_2(tmp_path, capsys, args, fragments):
    args = ["--env", "mo-hopper-v5", *args] if "--env" not in args else args
    code, out, err = cli(capsys, "run", *args, "--out", tmp_path / "run")
    assert code == 2, err
    one_line(err, *fragments)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("line", "fragment"),
    [
        ("hidden = [0]", "run.hidden must be a list of positive integers"),
        ("obs_std_floor = -0.1", "run.obs_std_floor must be a number in [0, inf]"),
        ("alive_shift = 1", "carry no healthy reward"),
    ],
)
def test_a_study_file_with_a_bad_value_is_one_line_and_exit_2(tmp_path, capsys, line, fragment):
    source = tmp_path / "s.toml"
    source.write_text(
        '[study]\nname = "s"\nseed = 1\nenvironments = ["mo-halfcheetah-v5"]\n'
        f'algorithms = ["nsga2"]\ntrials = 1\n[run]\n{line}\n'
    )
    code, _, err = cli(capsys, "study", source, "--out", tmp_path / "out")
    assert code == 2, err
    one_line(err, fragment)


# --- whole runs, studies and commands (slow) ------------------------------------------------

SETUP = {"hidden": (), "observation_filter": "mean-std", "alive_shift": 1.0}


def _held_out_seed(run) -> int:
    return int(json.loads((run / "config.json").read_text())["held_out"]["seed"])


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", [a for a in ALGORITHMS if a != "pgmorl"])
def test_every_population_algorithm_runs_each_set_up(algorithm, tmp_path):
    env_id = "mo-hopper-2obj-v5"  # two objectives: COMO-CMA-ES too
    spec = RunSpec(
        env_id,
        algorithm,
        pop_size=6,
        generations=2,
        episodes=2,
        max_episode_steps=40,
        held_out_episodes=2,
        seed=3,
        **SETUP,
    )
    spec.check_settings()
    record = run_spec(spec)
    run = write_run(tmp_path / "run", record)
    loaded = load_run(run)
    policy = loaded.policy
    assert policy is not None and policy.obs_normalisation and policy.hidden == ()
    d = policy.obs_dim
    assert loaded.weights.shape[1] == 2 * d + (d + 1) * policy.action_dim
    assert loaded.config["observation_filter"] == "mean-std" and loaded.config["alive_shift"] == 1
    assert np.all(loaded.weights[:, d : 2 * d] >= DEFAULTS.obs_std_floor)
    # the saved policies act as in training: their held-out returns come back exactly
    settings = loaded.evaluation_settings(2)
    again = evaluate(settings, loaded.weights, _held_out_seed(run)).mean_returns
    np.testing.assert_array_equal(again, loaded.held_out)
    assert loaded.history_fronts[max(loaded.history_fronts)].tolist() == loaded.front.tolist()


def _setup_run(root, **changes):
    """A CLI run of the whole set-up on mo-hopper-v5 (linear, normalised, shifted)."""
    run = root / "run"
    args = ["run", "--env", "mo-hopper-v5", "--algorithm", "nsga2", "--pop-size", "6"]
    args += ["--generations", "2", "--episodes", "2", "--max-episode-steps", "40"]
    args += ["--held-out-episodes", "3", "--hidden", "", "--observation-filter", "mean-std"]
    args += ["--alive-shift", "1", "--obs-std-floor", "0.02", "--out", str(run)]
    assert main(args) == 0
    return run


@pytest.mark.slow
def test_a_saved_normalised_policy_reloaded_in_a_fresh_process_gives_its_held_out_returns(
    tmp_path, capsys
):
    run = _setup_run(tmp_path)
    record = load_run(run)
    out = tmp_path / "again.csv"
    command = [sys.executable, "-m", "omopso_rl", "evaluate", str(run), "--episodes", "3"]
    command += ["--seed", str(_held_out_seed(run)), "--out", str(out), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run(command, check=True, capture_output=True, env=env)
    with open(out, newline="") as handle:
        rows = list(csv.reader(handle))[1:]
    again = np.array([[float(v) for v in row[1:]] for row in rows])
    np.testing.assert_array_equal(again, record.held_out)
    # held-out again (another number of episodes, then the run's own) gives the same bytes
    before = (run / "held_out.csv").read_bytes()
    assert main(["held-out", str(run), "--held-out-episodes", "2", "--force"]) == 0
    assert main(["held-out", str(run), "--held-out-episodes", "3", "--force"]) == 0
    assert (run / "held_out.csv").read_bytes() == before
    # the run's statistics are its states', floored; its front in the environment's units
    d = record.policy.obs_dim
    assert np.all(record.weights[:, d : 2 * d] >= 0.02)
    assert not np.allclose(record.weights[:, :d], 0.0)
    capsys.readouterr()


@pytest.mark.slow
def test_render_replays_a_normalised_linear_policy_as_the_engines_do(tmp_path):
    run = _setup_run(tmp_path)
    record = load_run(run)
    rendering = Rendering(episodes=2, seed=5, size=(32, 24))
    index = render_run(run, tmp_path / "videos", "all", rendering, progress=False)
    rendered = np.array([v["returns"] for v in index["videos"]])
    reference = evaluate(record.evaluation_settings(2, "gym"), record.weights, 5).mean_returns
    np.testing.assert_array_equal(rendered, reference)
    fast = evaluate(record.evaluation_settings(2, "fast"), record.weights, 5).mean_returns
    np.testing.assert_allclose(rendered, fast, rtol=1e-6, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "run_dir",
    [
        "docs/pgmorl-paper-swimmer-study/runs/mo-swimmer-v5/nsga2/trial_00",
        "docs/pgmorl-paper-halfcheetah-study/runs/mo-halfcheetah-v5/pgmorl/trial_02",
    ],
)
def test_a_folder_written_before_the_set_ups_loads_and_evaluates_as_before(run_dir):
    run = ROOT / run_dir
    record = load_run(run)
    assert "observation_filter" not in record.config and "alive_shift" not in record.config
    settings = record.evaluation_settings(10)
    assert not settings.normalises and not settings.records_states and not settings.alive_shift
    returns = evaluate(settings, record.weights, _held_out_seed(run)).mean_returns
    np.testing.assert_array_equal(returns, record.held_out)


STUDY = """
[study]
name = "setup"
seed = 23
paired = true
environments = ["mo-hopper-v5"]
algorithms = ["omopso-plus", "nsga2"]
trials = 2

[run]
pop_size = 6
generations = 2
episodes = 1
max_episode_steps = 40
held_out_episodes = 2
hidden = []
observation_filter = "mean-std"
alive_shift = 1
"""


@pytest.fixture(scope="module")
def setup_reference(tmp_path_factory):
    """The tiny paired study of the whole set-up, serially in this process."""
    folder = tmp_path_factory.mktemp("setup")
    source = write_study(folder, STUDY, "setup.toml")
    result = run_study(load_study(source), folder / "out", executor=SerialExecutor(), quiet=True)
    assert result.ok and len(result.completed) == 4
    return folder / "out"


@pytest.mark.slow
def test_a_paired_set_up_study_is_the_same_on_the_local_pool_and_ray(setup_reference, tmp_path):
    source = write_study(tmp_path, STUDY, "setup.toml")
    result = run_study(
        load_study(source), tmp_path / "local", executor=LocalExecutor(2), quiet=True
    )
    assert result.ok
    assert_same_runs(setup_reference, tmp_path / "local")
    pytest.importorskip("ray")
    study = load_study(source, {"executor": "ray", "workers": 2})
    assert run_study(study, tmp_path / "ray", quiet=True).ok
    assert_same_runs(setup_reference, tmp_path / "ray")
    for run in _runs(setup_reference):
        config = json.loads((run / "config.json").read_text())
        assert config["paired"]["trial_seed"] is not None and config["hidden"] == []


@pytest.mark.slow
def test_a_killed_set_up_study_resumes_to_the_same_bytes(setup_reference, tmp_path):
    source = write_study(tmp_path, STUDY, "setup.toml")
    out = tmp_path / "out"
    process = _start(source, out)
    _wait_for_runs(process, out, 1)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert len(_runs(out)) < 4
    assert run_study(load_study(source), out, executor=SerialExecutor(), quiet=True).ok
    assert_same_runs(setup_reference, out)


@pytest.mark.slow
def test_the_report_of_a_set_up_study_is_in_the_environments_units(setup_reference, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(setup_reference), "--out", str(out)]) == 0
    for run in _runs(setup_reference):
        record = load_run(run)
        # held-out returns carry the healthy reward of every step (1 per step, unshifted):
        # they are at least the shift's worth above what the shifted training would say
        assert np.all(record.held_out[:, 1] > 0)  # jump: 10 x height + 1 per step, positive
    assert (out / "table.csv").is_file() and (out / "final_indicators.csv").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["omopso", "nsga2", "cmaes-ws"])
def test_a_shifted_run_records_its_front_in_the_environments_units(algorithm, monkeypatch):
    from omopso_rl.evaluation import problem as problem_module

    seen: list[tuple[np.ndarray, np.ndarray]] = []
    original = problem_module.evaluate

    def spy(settings, weights, seed):
        result = original(settings, weights, seed)
        seen.extend(zip(np.array(weights, copy=True), result.mean_returns, strict=True))
        return result

    monkeypatch.setattr(problem_module, "evaluate", spy)
    spec = RunSpec(
        "mo-hopper-v5",
        algorithm,
        pop_size=6,
        generations=3,
        episodes=2,
        max_episode_steps=40,
        held_out_episodes=0,
        alive_shift=1.0,
    )
    record = run_spec(spec)
    for row, weights in zip(record.front, record.weights, strict=True):
        own = [returns for x, returns in seen if np.array_equal(x, weights)]
        assert any(np.array_equal(row, returns) for returns in own), row


def test_the_set_up_study_files_share_the_panel_full_budgets_seed_and_trials():
    root = ROOT / "studies"
    panel = load_study(root / "panel-full.toml")
    studies = {p.stem: load_study(p) for p in sorted(root.glob("setup-full-*.toml"))}
    assert len(studies) == 6
    setups = set()
    for name, study in studies.items():
        assert study.paired and study.seed == studies["setup-full-paper"].seed
        assert set(study.algorithms) == {
            "omopso",
            "omopso-plus",
            "nsga2",
            "agemoea2",
            "cmopso",
            "spea2",
        }
        for key in ("pop_size", "generations", "episodes", "max_episode_steps", "trials"):
            assert getattr(study, key) == getattr(panel, key), (name, key)
        assert study.held_out_episodes == panel.held_out_episodes
        shifted = study.alive_shift == 1.0
        assert set(study.environments) == (
            {"mo-hopper-v5"} if shifted else {"mo-hopper-v5", "mo-halfcheetah-v5"}
        )
        setups.add((study.hidden, study.observation_filter, shifted))
    assert setups == {
        (hidden, observation_filter, shifted)
        for hidden, observation_filter in [
            ((4, 4, 4), "none"),
            ((), "mean-std"),
            ((4, 4, 4), "mean-std"),
        ]
        for shifted in (False, True)
    }


def test_the_panel_on_the_recommended_set_up_is_the_paired_panel_on_that_set_up():
    """studies/panel-full-norm.toml: panel-full-paired's algorithms and OMOPSO-H, its budgets
    and trials, and setup-full-norm's seed and set-up, so that study's runs are its own."""
    root = ROOT / "studies"
    panel = load_study(root / "panel-full-norm.toml")
    paired = load_study(root / "panel-full-paired.toml")
    norm = load_study(root / "setup-full-norm.toml")
    recommended = load_study(root / "recommended-full.toml")
    assert panel.paired and panel.seed == norm.seed
    assert set(panel.algorithms) == set(paired.algorithms) | {"omopso-h"}
    assert set(norm.algorithms) <= set(panel.algorithms)
    assert set(panel.environments) == set(paired.environments) == set(norm.environments)
    for key in ("pop_size", "generations", "episodes", "max_episode_steps", "trials"):
        assert getattr(panel, key) == getattr(paired, key), key
    for key in ("held_out_episodes", "hidden", "observation_filter", "obs_std_floor"):
        assert getattr(panel, key) == getattr(norm, key) == getattr(recommended, key), key


@pytest.mark.parametrize(
    "name",
    ["mutation", "mutation-rate", "local-search", "mutated-share", "mutation-no-local-search"],
)
def test_an_ablation_on_the_recommended_set_up_differs_from_the_panel_only_in_its_options(name):
    """studies/ablation-full-norm-*.toml: the panel's OMOPSO-RL+ jobs with one addition changed,
    so that each of its runs is paired with the panel's run of the same trial (the same seed,
    trial seed and settings; docs/algorithm.md, "Why OMOPSO-RL+ collapses on hopper")."""
    panel = load_study(ROOT / "studies" / "panel-full-norm.toml")
    ablation = load_study(ROOT / "studies" / f"ablation-full-norm-{name}.toml")
    assert ablation.algorithms == ("omopso-plus",) and ablation.algorithm_options["omopso-plus"]
    assert not panel.algorithm_options["omopso-plus"]
    for key in ("seed", "paired", "environments", "trials"):
        assert getattr(ablation, key) == getattr(panel, key), key
    assert ablation.shared() == panel.shared()
    jobs = {(j.env_id, j.trial): j for j in panel.jobs() if j.algorithm == "omopso-plus"}
    for job in ablation.jobs():
        twin = jobs[(job.env_id, job.trial)]
        assert (job.seed, job.trial_seed) == (twin.seed, twin.trial_seed)
