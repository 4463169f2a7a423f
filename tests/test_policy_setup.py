"""The policy set-ups of ARS: linear policies, the running observation filter, the alive-bonus
shift (docs/algorithm.md, "Policy set-ups"), through every engine, the problem and the CLI."""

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
from omopso_rl.core.envs import HEALTHY_REWARD, describe, healthy_objectives, make_env
from omopso_rl.core.errors import UserError
from omopso_rl.core.normalisation import RunningStates
from omopso_rl.core.policies import PolicySpec
from omopso_rl.core.run_settings import DEFAULTS, SETTINGS, RunSettings
from omopso_rl.core.seeding import call_seed, episode_reset_seed
from omopso_rl.evaluation import EvaluationSettings, evaluate
from omopso_rl.evaluation.problem import MORLProblem, discounted_steps
from omopso_rl.jobs.executors import LocalExecutor
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.render import Rendering, render_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec
from omopso_rl.sensitivity.file import parse as parse_sensitivity
from omopso_rl.study import build_study, load_study, parse_study, run_study


def normalising_weights(env_id, n, hidden=(), seed=0):
    """Random policies of ``env_id`` with a normaliser of their own in front."""
    observation_space, action_space, _ = describe(env_id)
    spec = PolicySpec.from_spaces(observation_space, action_space, hidden)
    rng = np.random.default_rng(seed)
    d = spec.obs_dim
    mean = rng.normal(0.0, 0.5, (n, d))
    std = rng.uniform(0.2, 3.0, (n, d))
    return np.concatenate([mean, std, rng.uniform(-1, 1, (n, spec.n_weights))], axis=1)


def episode_states(env_id, spec, theta, reset_seed, limit):
    """The states a policy acts on in one episode, as a plain loop over MO-Gymnasium's env."""
    env = make_env(env_id, limit)
    layers, normaliser = spec.unflatten(theta), spec.normaliser(theta)
    obs, _ = env.reset(seed=reset_seed)
    states = []
    while True:
        states.append(np.asarray(obs, dtype=np.float64).ravel())
        action = spec.actions(spec.logits(layers, spec.normalise(np.ravel(obs), normaliser)))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.close()
            return np.array(states)


# --- settings: one declaration each ------------------------------------------------------


def test_an_empty_hidden_is_a_linear_policy_in_every_declaration():
    assert SETTINGS["hidden"].parse("") == () and SETTINGS["hidden"].check([]) == ()
    assert RunSettings.from_table({"hidden": []}).hidden == ()
    spec = PolicySpec(11, "continuous", 3, ())
    assert spec.layer_sizes == (11, 3) and spec.n_weights == (11 + 1) * 3
    study = build_study(
        parse_study(
            '[study]\nname = "s"\nseed = 1\nenvironments = ["mo-hopper-v5"]\n'
            'algorithms = ["nsga2"]\ntrials = 1\n[run]\nhidden = []\n'
            'observation_filter = "mean-std"\nobs_std_floor = 0.5\nalive_shift = 1\n'
        ),
        "s.toml",
    )
    assert (study.hidden, study.observation_filter, study.obs_std_floor, study.alive_shift) == (
        (),
        "mean-std",
        0.5,
        1.0,
    )
    sensitivity = parse_sensitivity(
        '[sensitivity]\nname = "x"\n[run]\nhidden = []\nobservation_filter = "mean-std"\n'
    )
    assert sensitivity["run"]["hidden"] == [] and sensitivity["run"]["observation_filter"]


def test_the_defaults_are_the_papers():
    spec = RunSpec("mo-hopper-v5")
    assert (spec.hidden, spec.observation_filter, spec.alive_shift) == ((4, 4, 4), "none", 0.0)
    settings = EvaluationSettings.of(spec, spec.env_id)
    assert not settings.normalises and not settings.records_states
    problem = MORLProblem(settings)
    assert not problem.keeps_evaluations and not problem.policy_spec.obs_normalisation
    assert problem.n_var == problem.policy_spec.n_weights


def test_which_objectives_carry_the_healthy_reward():
    for env_id, (value, objectives) in HEALTHY_REWARD.items():
        n_objectives = describe(env_id)[2]
        assert objectives == tuple(range(n_objectives)), env_id  # every objective
        assert value == (5.0 if "humanoid" in env_id else 1.0)
    for env_id in ("mo-halfcheetah-v5", "mo-swimmer-v5", "mo-reacher-v5"):
        assert healthy_objectives(env_id) == ()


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


# --- the observation filter's statistics ---------------------------------------------------


def test_running_states_are_the_sample_mean_and_std_of_all_states():
    rng = np.random.default_rng(3)
    batches = [rng.normal(5.0, 2.0, (n, 4)) for n in (1, 7, 30)]
    batches[1][:, 3] = 2.0  # entry 3 constant after the first batch
    states = RunningStates(4)
    assert [a.tolist() for a in states.normaliser(0.01)] == [[0.0] * 4, [1.0] * 4]
    for batch in batches:
        states.add(len(batch), batch.sum(axis=0), (batch * batch).sum(axis=0))
    every = np.concatenate(batches)
    mean, std = states.normaliser(0.0)
    np.testing.assert_allclose(mean, every.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(std, every.std(axis=0, ddof=1), rtol=1e-9)
    floored = states.normaliser(100.0)[1]
    assert np.all(floored == 100.0)
    constant = RunningStates(2)
    constant.add(3, np.array([3.0, 6.0]), np.array([3.0, 12.0]))  # three states [1, 2]
    assert constant.normaliser(0.0)[1].tolist() == [1.0, 1.0]  # sigma 0: only centred


@pytest.mark.parametrize(
    ("env_id", "cap"), [("mo-hopper-v5", 150), ("mo-halfcheetah-v5", 40), ("mo-walker2d-v5", 60)]
)
def test_both_engines_are_identical_on_linear_normalised_policies(env_id, cap):
    weights = normalising_weights(env_id, 3, seed=1)
    kwargs = dict(episodes=2, max_episode_steps=cap, hidden=(), observation_filter="mean-std")
    reference = evaluate(EvaluationSettings(env_id, engine="gym", **kwargs), weights, 5)
    fast = evaluate(EvaluationSettings(env_id, engine="fast", workers=2, **kwargs), weights, 5)
    np.testing.assert_allclose(fast.returns, reference.returns, rtol=1e-6, atol=0)
    assert (fast.steps, fast.diverged) == (reference.steps, reference.diverged)
    np.testing.assert_array_equal(fast.lengths, reference.lengths)
    np.testing.assert_array_equal(fast.state_counts, reference.state_counts)
    np.testing.assert_allclose(fast.state_sums, reference.state_sums, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.state_squares, reference.state_squares, rtol=1e-9)
    assert np.all(reference.state_counts == reference.lengths)
    if env_id == "mo-hopper-v5":
        assert reference.lengths.min() < cap  # early terminations covered


def test_the_generic_path_records_the_same_states():
    env_id = "mo-mountaincarcontinuous-v0"
    weights = normalising_weights(env_id, 2, hidden=(3,), seed=2)
    kwargs = dict(episodes=2, max_episode_steps=30, hidden=(3,), observation_filter="mean-std")
    reference = evaluate(EvaluationSettings(env_id, engine="gym", **kwargs), weights, 1)
    fast = evaluate(EvaluationSettings(env_id, engine="fast", **kwargs), weights, 1)
    np.testing.assert_array_equal(fast.returns, reference.returns)
    np.testing.assert_array_equal(fast.state_sums, reference.state_sums)
    np.testing.assert_array_equal(fast.state_counts, reference.state_counts)


def test_the_states_recorded_are_the_states_the_policy_acts_on():
    env_id, cap = "mo-hopper-v5", 80
    weights = normalising_weights(env_id, 2, seed=4)
    settings = EvaluationSettings(
        env_id, episodes=2, max_episode_steps=cap, hidden=(), observation_filter="mean-std"
    )
    result = evaluate(settings, weights, 9)
    spec = settings.policy_spec(*describe(env_id)[:2])
    for i in range(2):
        for j in range(2):
            states = episode_states(env_id, spec, weights[i], episode_reset_seed(9, j), cap)
            assert result.state_counts[i, j] == len(states) == result.lengths[i, j]
            np.testing.assert_allclose(result.state_sums[i, j], states.sum(axis=0), rtol=1e-12)
            np.testing.assert_allclose(
                result.state_squares[i, j], (states * states).sum(axis=0), rtol=1e-12
            )


def _problem(**run) -> MORLProblem:
    run = {"episodes": 2, "max_episode_steps": 60, "hidden": (), **run}
    return MORLProblem(EvaluationSettings.on("mo-hopper-v5", **run), seed=7)


def test_the_statistics_are_fixed_in_a_generation_and_updated_from_all_its_states():
    problem = _problem(observation_filter="mean-std", obs_std_floor=0.05)
    X = np.random.default_rng(0).uniform(-1, 1, (3, problem.n_var))
    assert problem.n_var == (11 + 1) * 3
    F0 = problem.evaluate(X)
    problem.evaluate(X[:1])  # a second call of the same generation: the same statistics
    assert len(problem.normalisers) == 1
    spec = problem.policy_spec
    states = []
    for k, rows in enumerate([X, X[:1]]):
        seed = call_seed(problem.seed, k)
        for x in rows:
            theta = np.concatenate([np.zeros(11), np.ones(11), x])
            for j in range(2):
                states.append(
                    episode_states("mo-hopper-v5", spec, theta, episode_reset_seed(seed, j), 60)
                )
    every = np.concatenate(states)
    problem.end_generation()
    mean, std = problem.normalisers[1]
    np.testing.assert_allclose(mean, every.mean(axis=0), rtol=1e-10)
    np.testing.assert_allclose(std, np.maximum(every.std(axis=0, ddof=1), 0.05), rtol=1e-8)
    F1 = problem.evaluate(X)  # the next generation sees the new statistics
    assert not np.array_equal(F0, F1)
    weights = problem.policies_of(F1, X)  # each member keeps the statistics it was evaluated with
    np.testing.assert_array_equal(weights[:, :11], np.broadcast_to(mean, (3, 11)))
    np.testing.assert_array_equal(weights[:, 11:22], np.broadcast_to(std, (3, 11)))
    np.testing.assert_array_equal(weights[:, 22:], X)
    np.testing.assert_array_equal(
        problem.policies_of(F0, X)[:, :22], np.tile([0.0] * 11 + [1.0] * 11, (3, 1))
    )
    saved = problem.saved_settings()
    replay = evaluate(saved, weights, call_seed(problem.seed, 2)).mean_returns
    np.testing.assert_array_equal(-replay, F1)  # a saved policy acts as in training
    assert not saved.records_states


def test_the_shift_is_taken_per_step_from_training_returns_only():
    X = np.random.default_rng(1).uniform(-1, 1, (4, (11 + 1) * 3))
    plain, shifted = _problem(), _problem(alive_shift=1.0, gamma=0.9)
    own = plain.evaluate(X)
    trained = shifted.evaluate(X)
    result = evaluate(
        EvaluationSettings.on(
            "mo-hopper-v5", episodes=2, max_episode_steps=60, hidden=(), gamma=0.9
        ),
        X,
        call_seed(7, 0),
    )
    taken = discounted_steps(result.lengths, 0.9).mean(axis=1)
    np.testing.assert_allclose(trained, -result.mean_returns + taken[:, None], rtol=1e-12)
    assert np.all(result.lengths < 60)  # random hoppers fall: the shift differs per episode
    plain_gamma = _problem(gamma=0.9).evaluate(X)
    np.testing.assert_array_equal(shifted.returns_of(trained, X), plain_gamma)
    assert not np.array_equal(own, plain_gamma)
    # A member whose returns are the mean of its evaluations (OMOPSO-RL+'s re-evaluations)
    again = shifted.evaluate(X[:1])
    mean = (trained[:1] + again) / 2
    back = shifted.returns_of(mean, X[:1])
    first, second = shifted._evaluated[next(iter(shifted._evaluated))][:2]
    np.testing.assert_allclose(back, mean + ((first[1] - first[0]) + (second[1] - second[0])) / 2)
    assert discounted_steps(np.array([3]), 1.0).tolist() == [3.0]
    np.testing.assert_allclose(discounted_steps(np.array([3]), 0.5), [1.75])


def test_a_shift_on_an_environment_without_healthy_reward_is_refused():
    with pytest.raises(UserError, match="mo-swimmer-v5, whose objectives carry no healthy"):
        EvaluationSettings.on("mo-swimmer-v5", alive_shift=0.5)
    assert json.dumps(list(HEALTHY_REWARD))  # the message names them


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
    assert main(["held-out", str(run), "--episodes", "2", "--force"]) == 0
    assert main(["held-out", str(run), "--episodes", "3", "--force"]) == 0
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
    run = Path(__file__).parent.parent / run_dir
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
    root = Path(__file__).parent.parent / "studies"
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
