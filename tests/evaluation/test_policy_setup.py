"""The policy set-ups of ARS: linear policies, the running observation filter, the alive-bonus
shift (docs/algorithm.md, "Policy set-ups"): their declarations, both engines' state records,
the filter's generation rule and the shift of the training returns in the problem.
tests/end_to_end/test_policy_setup_runs.py runs them through runs, studies and commands."""

from __future__ import annotations

import numpy as np
import pytest

from omopso_rl.core.envs import HEALTHY_REWARD, describe, healthy_objectives, make_env
from omopso_rl.core.errors import UserError
from omopso_rl.core.normalisation import RunningStates
from omopso_rl.core.policies import PolicySpec
from omopso_rl.core.run_settings import SETTINGS, RunSettings
from omopso_rl.core.seeding import call_seed, episode_reset_seed
from omopso_rl.evaluation import EvaluationSettings, evaluate
from omopso_rl.evaluation.problem import MORLProblem, discounted_steps
from omopso_rl.run.runner import RunSpec
from omopso_rl.sensitivity.file import parse as parse_sensitivity
from omopso_rl.study import build_study, parse_study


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
    with pytest.raises(
        UserError, match="mo-swimmer-v5, whose objectives carry no healthy"
    ) as caught:
        EvaluationSettings.on("mo-swimmer-v5", alive_shift=0.5)
    assert all(env_id in str(caught.value) for env_id in HEALTHY_REWARD)  # where it applies
    assert EvaluationSettings.on("mo-walker2d-v5", alive_shift=0.5).alive_shift == 0.5
