"""Exact returns on the stub environment, for the reference engine and the default one."""

import numpy as np
import pytest

from omopso_rl.core.envs import describe
from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.core.seeding import action_generator
from omopso_rl.evaluation import DEFAULT_ENGINE, DIVERGED_RETURN, ENGINES, evaluate_policies
from omopso_rl.evaluation.problem import make_problem

ENGINE_NAMES = sorted(ENGINES)


def zero_weights(env_id, n=2):
    observation_space, action_space, _ = describe(env_id)
    return np.zeros((n, PolicySpec.from_spaces(observation_space, action_space).n_weights))


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_truncated_episode_return_is_exact(engine):
    # zero weights: action = midpoint of [-2, 4] = 1; the time limit truncates at 5 steps
    r = evaluate_policies(
        "stub-continuous-v0", zero_weights("stub-continuous-v0"), episodes=3, seed=7, engine=engine
    )
    np.testing.assert_allclose(r, [[5.0, 5.0], [5.0, 5.0]])


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_terminated_episode_and_step_cap_and_discount(engine):
    w = zero_weights("stub-terminating-v0", 1)
    np.testing.assert_allclose(
        evaluate_policies("stub-terminating-v0", w, episodes=2, engine=engine), [[3.0, 3.0]]
    )
    np.testing.assert_allclose(
        evaluate_policies("stub-continuous-v0", w, episodes=2, engine=engine, max_episode_steps=2),
        [[2.0, 2.0]],
    )
    discounted = sum(0.5**t for t in range(5))
    np.testing.assert_allclose(
        evaluate_policies("stub-continuous-v0", w, episodes=1, engine=engine, gamma=0.5),
        [[discounted, discounted]],
    )


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_discrete_actions_use_the_seeded_stream(engine):
    # zero weights: uniform over 3 actions, so action_t = floor(3 u_t) of episode j's stream
    seed, episodes = 11, 4
    expected = np.mean(
        [np.floor(3 * action_generator(seed, j).random(5)).sum() for j in range(episodes)]
    )
    r = evaluate_policies(
        "stub-discrete-v0",
        zero_weights("stub-discrete-v0", 3),
        episodes=episodes,
        seed=seed,
        engine=engine,
    )
    np.testing.assert_allclose(r, np.tile([5.0, expected], (3, 1)))


@pytest.mark.parametrize("engine", ENGINE_NAMES)
def test_non_finite_reward_gives_the_diverged_return(engine):
    r = evaluate_policies("stub-nan-v0", zero_weights("stub-nan-v0", 1), episodes=2, engine=engine)
    np.testing.assert_array_equal(r, [[DIVERGED_RETURN, DIVERGED_RETURN]])


def test_problem_negates_returns_and_counts_in_one_place():
    problem = make_problem("stub-terminating-v0", episodes=2)
    out = {}
    problem._evaluate(np.zeros((4, problem.n_var)), out)
    np.testing.assert_allclose(out["F"], -3.0)
    assert problem.counts() == {"evaluations": 4, "episodes": 8, "steps": 24, "diverged": 0}
    assert problem.n_obj == 2 and problem.n_var == PolicySpec(2, "continuous", 1).n_weights


def test_mujoco_episodes_are_seeded():
    w = np.random.default_rng(0).uniform(-1, 1, (2, zero_weights("mo-hopper-v5").shape[1]))
    kwargs = dict(episodes=2, max_episode_steps=30)
    a = evaluate_policies("mo-hopper-v5", w, seed=1, **kwargs)
    b = evaluate_policies("mo-hopper-v5", w, seed=1, **kwargs)
    c = evaluate_policies("mo-hopper-v5", w, seed=2, **kwargs)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_bad_input_is_a_user_error():
    with pytest.raises(UserError, match="unknown environment"):
        evaluate_policies("mo-nonexistent-v9", np.zeros((1, 3)))
    with pytest.raises(UserError, match="episodes"):
        evaluate_policies("stub-continuous-v0", zero_weights("stub-continuous-v0"), episodes=0)
    with pytest.raises(UserError, match="engine"):
        evaluate_policies("stub-continuous-v0", zero_weights("stub-continuous-v0"), engine="x")
    with pytest.raises(UserError, match="multi-objective"):
        make_problem("CartPole-v1")
    assert DEFAULT_ENGINE in ENGINES
