"""The public API's policy object: a saved policy played in ``mo_gymnasium.make(...)`` gives the
run's held-out returns for the same episode seeds (continuous with a normalising policy, as
PGMORL's are, and discrete); greedy and sampling modes; evaluate_run uses the run's settings;
history written as the run goes, and the per-generation callback."""

from __future__ import annotations

import mo_gymnasium as mo_gym
import numpy as np
import pytest

import omopso_rl
from omopso_rl import UserError

TINY = dict(pop_size=4, generations=1, episodes=1, max_episode_steps=20, held_out_episodes=2)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("trained")
    made = {}
    # mean-std: each saved policy normalises its observations, the form of PGMORL's policies
    for env_id, extra in (
        ("mo-swimmer-v5", dict(observation_filter="mean-std")),
        ("mo-mountaincar-v0", {}),
    ):
        made[env_id] = root / env_id
        omopso_rl.train(env_id, out=made[env_id], seed=3, **TINY, **extra)
    return made


@pytest.mark.parametrize("env_id", ["mo-swimmer-v5", "mo-mountaincar-v0"])
def test_a_saved_policy_replays_the_held_out_returns(folders, env_id):
    run = omopso_rl.load_run(folders[env_id])
    assert run.env_id == env_id and len(run) == len(run.front) == len(run.held_out)
    env = mo_gym.make(env_id, max_episode_steps=run.settings.max_episode_steps)
    episodes = run.held_out_episodes()
    assert len(episodes) == TINY["held_out_episodes"]
    for policy in run:
        returns = np.mean([policy.rollout(env, episode) for episode in episodes], axis=0)
        np.testing.assert_array_equal(returns, policy.held_out_returns)
        np.testing.assert_array_equal(policy.front_returns, run.front[policy.index])
    np.testing.assert_array_equal(omopso_rl.evaluate_run(run), run.held_out)
    np.testing.assert_array_equal(
        omopso_rl.evaluate_run(folders[env_id], engine="gym"), run.held_out
    )


def test_the_normalising_policy_is_saved_with_its_statistics(folders):
    run = omopso_rl.load_run(folders["mo-swimmer-v5"])
    assert run.settings.policy is not None and run.settings.policy.obs_normalisation
    assert run[0].normaliser is not None


def test_a_policy_acts_on_one_observation(folders):
    discrete = omopso_rl.load_run(folders["mo-mountaincar-v0"])[0]
    obs = np.array([-0.5, 0.0])
    probabilities = discrete.probabilities(obs)
    assert discrete(obs, greedy=True) == int(np.argmax(probabilities))
    assert discrete.predict(obs) == (int(np.argmax(probabilities)), None)
    assert discrete(obs, uniform=0.0) == int(np.argmax(np.cumsum(probabilities) > 0.0))
    sampled = {discrete(obs, rng=np.random.default_rng(s)) for s in range(40)}
    assert sampled <= set(range(3)) and isinstance(next(iter(sampled)), int)
    continuous = omopso_rl.load_run(folders["mo-swimmer-v5"])[0]
    action = continuous(np.zeros(8))
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
    with pytest.raises(UserError, match="takes 8 observations"):
        continuous(np.zeros(3))
    env = mo_gym.make("mo-mountaincar-v0", max_episode_steps=5)
    greedy = [discrete.rollout(env, 7, greedy=True) for _ in range(2)]
    np.testing.assert_array_equal(greedy[0], greedy[1])


def test_training_episodes_are_the_first_calls(folders):
    run = omopso_rl.load_run(folders["mo-mountaincar-v0"])
    first = run.training_episodes(0)
    assert len(first) == TINY["episodes"]
    held = {e.reset_seed for e in run.held_out_episodes()}
    assert held.isdisjoint(e.reset_seed for k in range(4) for e in run.training_episodes(k))


def test_evaluate_run_without_held_out_needs_episodes_and_seed(tmp_path):
    out = tmp_path / "run"
    omopso_rl.train("mo-mountaincar-v0", out=out, **{**TINY, "held_out_episodes": 0})
    with pytest.raises(UserError, match="give evaluate_run episodes and seed"):
        omopso_rl.evaluate_run(out)
    assert omopso_rl.evaluate_run(out, episodes=1, seed=5).shape[1] == 3
    with pytest.raises(UserError, match="no held-out returns"):
        omopso_rl.load_run(out).held_out_episodes()


def test_a_test_problem_has_no_policies(tmp_path):
    omopso_rl.train("zdt1", out=tmp_path / "z", pop_size=4, generations=1)
    with pytest.raises(UserError, match="no policies"):
        omopso_rl.load_run(tmp_path / "z")


def test_history_is_written_as_the_run_goes(tmp_path):
    rows, lines = [], []
    live = tmp_path / "live.csv"

    def watch(row):  # the live file holds every row by the time its callback runs
        rows.append(row)
        lines.append(len(live.read_text().splitlines()))

    omopso_rl.train(
        "zdt1", out=tmp_path / "z", pop_size=4, generations=3, on_generation=watch, history=live
    )
    assert [r["generation"] for r in rows] == [0, 1, 2, 3]
    assert lines == [2, 3, 4, 5]  # the header, then one row per generation so far
    assert live.read_bytes() == (tmp_path / "z" / "history.csv").read_bytes()


def test_hypervolume_at_a_reference_point():
    assert omopso_rl.hypervolume_at([[1.0, 2.0], [2.0, 1.0]], [0.0, 0.0]) == 3.0
    assert omopso_rl.hypervolume_at([[-1.0, 5.0]], [0.0, 0.0]) == 0.0
    with pytest.raises(UserError, match="2 objectives, the reference point 3"):
        omopso_rl.hypervolume_at([[1.0, 2.0]], [0.0, 0.0, 0.0])


def test_the_public_names_are_those_imported_when_used():
    assert set(omopso_rl.__all__) == {*omopso_rl._MODULES, "__version__"}
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        omopso_rl.nothing  # noqa: B018


def test_the_public_names_have_docstrings():
    for name in omopso_rl.__all__:
        if name != "__version__":
            assert getattr(omopso_rl, name).__doc__, name
