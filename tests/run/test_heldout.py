"""Held-out evaluation: seeds disjoint from training, the run folder entry, the add command."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
import stub_env

from omopso_rl.cli import main
from omopso_rl.core.errors import UserError
from omopso_rl.core.seeding import call_seed, derive_seed, episode_reset_seed, evaluation_seed
from omopso_rl.run import held_out as heldout
from omopso_rl.run.folder import HELD_OUT_FILE, load_run, write_run
from omopso_rl.run.held_out import (
    add_held_out,
    choose_seed,
    evaluate_held_out,
    reset_seeds,
    settings_of,
    training_reset_seeds,
)
from omopso_rl.run.runner import RunSpec, run
from omopso_rl.study import load_study, run_study

STUB = "stub-continuous-v0"  # 5 steps per episode, returns known exactly


def stub_spec(**changes) -> RunSpec:
    settings = dict(env_id=STUB, algorithm="nsga2", pop_size=4, generations=2, episodes=2, seed=5)
    return RunSpec(**{**settings, **changes})


@pytest.fixture
def reset_log(monkeypatch):
    """Every seed the stub environment is reset with, tagged training or held-out."""
    log: list[tuple[str, int]] = []
    phase = {"name": "training"}
    original_reset = stub_env.StubMOEnv.reset

    def reset(self, *, seed=None, options=None):
        log.append((phase["name"], seed))
        return original_reset(self, seed=seed, options=options)

    original_evaluate = heldout.evaluate

    def held_out_evaluate(*args):
        phase["name"] = "held-out"
        return original_evaluate(*args)

    monkeypatch.setattr(stub_env.StubMOEnv, "reset", reset)
    monkeypatch.setattr(heldout, "evaluate", held_out_evaluate)
    return log


def test_held_out_episodes_are_disjoint_from_every_training_episode(reset_log):
    spec = stub_spec(held_out_episodes=7)
    record = run(spec)
    info = record.config["held_out"]
    training = {s for phase, s in reset_log if phase == "training"}
    held = {s for phase, s in reset_log if phase == "held-out"}
    calls = record.config["evaluation_calls"]
    # the seeds the run's training calls used are exactly those the rule avoids ...
    assert calls == spec.generations + 1  # NSGA-II: one call per generation
    assert training == training_reset_seeds(spec.seed, calls, spec.episodes)
    assert len(training) == calls * spec.episodes
    # ... and the held-out call used its own, none of them a training seed
    assert held == set(reset_seeds(info["seed"], 7)) and len(held) == 7
    assert training.isdisjoint(held)
    assert info["seed"] == derive_seed(spec.seed, "held-out", info["candidate"])
    assert (info["episodes"], info["training_calls"], info["training_episodes"]) == (7, calls, 2)


def test_a_colliding_candidate_is_passed_over_deterministically():
    run_seed, episodes = 3, 4
    candidates = [derive_seed(run_seed, "held-out", i) for i in range(3)]
    assert choose_seed(run_seed, episodes, set()) == (candidates[0], 0)
    # one training episode that shares its reset seed with episode 2 of the first candidate
    used = {episode_reset_seed(candidates[0], 2), 12345}
    assert choose_seed(run_seed, episodes, used) == (candidates[1], 1)
    used.add(episode_reset_seed(candidates[1], 0))
    assert choose_seed(run_seed, episodes, used) == (candidates[2], 2)
    # a collision beyond the held-out episodes counted is no collision
    assert choose_seed(run_seed, 2, {episode_reset_seed(candidates[0], 2)})[1] == 0


def test_a_forced_collision_moves_the_run_to_the_next_candidate(monkeypatch):
    base = run(stub_spec(held_out_episodes=3))
    first = derive_seed(5, "held-out", 0)
    real = heldout.training_reset_seeds

    def colliding(run_seed, calls, episodes):
        return real(run_seed, calls, episodes) | {episode_reset_seed(first, 1)}

    monkeypatch.setattr(heldout, "training_reset_seeds", colliding)
    moved = run(stub_spec(held_out_episodes=3))
    assert base.config["held_out"]["candidate"] == 0
    assert moved.config["held_out"]["candidate"] == 1
    assert moved.config["held_out"]["seed"] == derive_seed(5, "held-out", 1)
    np.testing.assert_array_equal(moved.front, base.front)


def test_training_seeds_follow_the_problem_seed_scheme():
    seeds = training_reset_seeds(9, 3, 2)
    problem_seed = evaluation_seed(9)
    assert problem_seed == derive_seed(9, "evaluation")
    expected = {
        episode_reset_seed(derive_seed(problem_seed, k), j) for k in range(3) for j in (0, 1)
    }
    assert seeds == expected
    assert call_seed(problem_seed, 2) == derive_seed(problem_seed, 2)


def test_held_out_returns_and_steps_stay_out_of_the_search_budget():
    with_held_out = run(stub_spec(held_out_episodes=6))
    without = run(stub_spec(held_out_episodes=0))
    for column in ("evaluations", "episodes", "steps"):
        np.testing.assert_array_equal(with_held_out.history[column], without.history[column])
    np.testing.assert_array_equal(with_held_out.front, without.front)
    np.testing.assert_array_equal(with_held_out.weights, without.weights)
    assert without.held_out is None and "held_out" not in without.config
    k = len(with_held_out.front)
    info = with_held_out.config["held_out"]
    assert info["steps"] == k * 6 * 5 and info["diverged"] == 0  # 5 steps per stub episode
    assert with_held_out.held_out.shape == with_held_out.front.shape
    # the stub's return is [5, 5 a]: the first objective is exact, the second as training
    np.testing.assert_array_equal(with_held_out.held_out[:, 0], np.full(k, 5.0))
    np.testing.assert_allclose(with_held_out.held_out, with_held_out.front)


def test_run_folder_round_trip_and_checks(tmp_path):
    record = run(stub_spec(held_out_episodes=3))
    folder = write_run(tmp_path / "run", record)
    loaded = load_run(folder)
    np.testing.assert_array_equal(loaded.held_out, record.held_out)
    assert loaded.config["held_out"] == record.config["held_out"]
    header = (folder / HELD_OUT_FILE).read_text().splitlines()[0]
    assert header == ",".join(record.objective_names)
    # one row short: corrupt, in one line
    lines = (folder / HELD_OUT_FILE).read_text().splitlines()
    (folder / HELD_OUT_FILE).write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(UserError, match="held_out.csv does not match front.csv") as error:
        load_run(folder)
    assert "\n" not in str(error.value)
    (folder / HELD_OUT_FILE).unlink()
    with pytest.raises(UserError, match="held_out.csv is missing"):
        load_run(folder)


def test_a_held_out_file_without_its_config_entry_is_a_leftover(tmp_path):
    folder = write_run(tmp_path / "run", run(stub_spec(held_out_episodes=0)))
    (folder / HELD_OUT_FILE).write_text("garbage\n")
    assert load_run(folder).held_out is None


def test_add_command_writes_what_the_run_writes_byte_for_byte(tmp_path):
    in_run = write_run(tmp_path / "in_run", run(stub_spec(held_out_episodes=4)))
    later = write_run(tmp_path / "later", run(stub_spec(held_out_episodes=0)))
    assert not (later / HELD_OUT_FILE).exists()
    assert add_held_out(later, episodes=4, workers=2) is True
    for name in (HELD_OUT_FILE, "config.json", "front.csv", "history_fronts.csv"):
        assert (later / name).read_bytes() == (in_run / name).read_bytes(), name
    assert add_held_out(later, episodes=4) is False  # already there: nothing evaluated
    with pytest.raises(UserError, match="over 4 episodes, not 2; pass --force"):
        add_held_out(later, episodes=2)
    assert (later / HELD_OUT_FILE).read_bytes() == (in_run / HELD_OUT_FILE).read_bytes()
    assert add_held_out(later, episodes=2, force=True) is True
    assert load_run(later).config["held_out"]["episodes"] == 2


def test_folder_without_recorded_calls_avoids_a_superset_of_the_training_seeds(tmp_path):
    """Folders from before ``evaluation_calls`` bound the calls by the evaluations."""
    record = run(stub_spec(held_out_episodes=0))
    del record.config["evaluation_calls"]
    folder = write_run(tmp_path / "old", record)
    add_held_out(folder, episodes=3)
    info = load_run(folder).config["held_out"]
    evaluations = int(record.history["evaluations"][-1])
    assert info["training_calls"] == evaluations > 3  # 3 real calls
    used = training_reset_seeds(5, evaluations, 2)
    assert used >= training_reset_seeds(5, 3, 2)
    assert used.isdisjoint(reset_seeds(info["seed"], 3))


def test_an_interrupted_add_leaves_a_readable_folder_and_resumes(tmp_path, monkeypatch):
    folder = write_run(tmp_path / "run", run(stub_spec(held_out_episodes=3)))
    expected = (folder / HELD_OUT_FILE).read_bytes()
    from omopso_rl.run import folder as runfolder

    real = runfolder._replace_file
    writes = []

    def fail_on_the_last_write(path, write):
        writes.append(path.name)
        if len(writes) == 4:  # config.json with the new entry
            raise KeyboardInterrupt
        real(path, write)

    monkeypatch.setattr(runfolder, "_replace_file", fail_on_the_last_write)
    with pytest.raises(KeyboardInterrupt):
        add_held_out(folder, episodes=5, force=True)
    assert writes == ["config.json", HELD_OUT_FILE, "held_out_discounted.csv", "config.json"]
    assert load_run(folder).held_out is None  # old entry gone, new file not yet described
    assert not [p for p in folder.iterdir() if ".partial-" in p.name]
    monkeypatch.setattr(runfolder, "_replace_file", real)
    assert add_held_out(folder, episodes=3) is True
    assert (folder / HELD_OUT_FILE).read_bytes() == expected


def test_settings_of_a_run_are_its_training_settings():
    record = run(stub_spec(held_out_episodes=0, max_episode_steps=3, gamma=0.5))
    settings = settings_of(record.config, workers=3)
    assert (settings.env_id, settings.episodes, settings.max_episode_steps) == (STUB, 2, 3)
    assert (settings.gamma, settings.hidden, settings.workers) == (0.5, (4, 4, 4), 3)
    with pytest.raises(UserError, match="lacks a run setting"):
        settings_of({"env_id": STUB})
    with pytest.raises(UserError, match="at least 1"):
        evaluate_held_out(settings, record.weights, run_seed=1, training_calls=1, episodes=0)


TINY_STUDY = """
[study]
seed = 4
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2"]
trials = 2

[run]
pop_size = 4
generations = 1
episodes = 1
max_episode_steps = 20
held_out_episodes = {episodes}
"""


@pytest.mark.slow
def test_held_out_command_on_a_study_folder(tmp_path, capsys):
    for name, episodes in (("with", 2), ("without", 0)):
        source = tmp_path / f"{name}.toml"
        source.write_text(textwrap.dedent(TINY_STUDY.format(episodes=episodes)))
        result = run_study(load_study(source), tmp_path / name, quiet=True)
        assert result.ok
    with_runs = sorted((tmp_path / "with" / "runs").glob("*/*/trial_*"))
    without_runs = sorted((tmp_path / "without" / "runs").glob("*/*/trial_*"))
    assert len(with_runs) == 2 and not any((r / HELD_OUT_FILE).exists() for r in without_runs)
    # a corrupt folder fails alone, in one line; the others get their returns
    broken = tmp_path / "without" / "runs" / "extra" / "trial_00"
    broken.mkdir(parents=True)
    (broken / "config.json").write_text("{}")
    code = main(["held-out", str(tmp_path / "without"), "--held-out-episodes", "2", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "2 run(s) added, 0 already had them, 1 failed" in out
    assert "not a complete run folder" in err and "Traceback" not in err
    for a, b in zip(with_runs, without_runs, strict=True):
        assert (a / HELD_OUT_FILE).read_bytes() == (b / HELD_OUT_FILE).read_bytes()
        config_a = json.loads((a / "config.json").read_text())
        config_b = json.loads((b / "config.json").read_text())
        assert config_a["held_out"] == config_b["held_out"]
    # resumable: nothing left to do but the broken folder
    main(["held-out", str(tmp_path / "without"), "--held-out-episodes", "2", "--quiet"])
    assert "0 run(s) added, 2 already had them, 1 failed" in capsys.readouterr().out
    # one run folder alone works too
    assert main(["held-out", str(without_runs[0]), "--held-out-episodes", "2", "--quiet"]) == 0
    assert main(["held-out", str(tmp_path / "nothing"), "--quiet"]) == 2
    assert "no such directory" in capsys.readouterr().err


@pytest.mark.slow
def test_study_setting_is_checked_and_an_old_folder_resumes_without_held_out(tmp_path):
    source = tmp_path / "s.toml"
    source.write_text(textwrap.dedent(TINY_STUDY.format(episodes=-1)))
    with pytest.raises(UserError, match="held_out_episodes must be at least 0"):
        load_study(source)
    source.write_text(
        textwrap.dedent(TINY_STUDY.format(episodes=2)).replace("trials = 2", "trials = 1")
    )
    out = tmp_path / "out"
    run_study(load_study(source), out, quiet=True)
    # a study folder started before the setting existed: its identity has no such key
    marker = out / "study.json"
    stored = json.loads(marker.read_text())
    del stored["identity"]["held_out_episodes"]
    text = (
        source.read_text()
        .replace("held_out_episodes = 2\n", "")
        .replace("trials = 1", "trials = 2")
    )
    stored["identity"]["trials"] = 2
    marker.write_text(json.dumps(stored))
    source.write_text(text)
    result = run_study(load_study(source), out, quiet=True)
    assert result.ok and len(result.completed) == 1
    new = load_run(result.completed[0].folder(out))
    assert new.held_out is None  # the folder's setting (none) wins over the default
    source.write_text(text.replace("[run]", "[run]\nheld_out_episodes = 3"))
    with pytest.raises(UserError, match="held_out_episodes: 3 here, None there"):
        run_study(load_study(source), out, quiet=True)
