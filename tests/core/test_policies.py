import gymnasium as gym
import numpy as np
import pytest

from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec, softmax


def spec_continuous(hidden=(4, 4, 4)):
    obs = gym.spaces.Box(-np.inf, np.inf, (5,))
    act = gym.spaces.Box(np.array([-1.0, 0.0]), np.array([1.0, 3.0]))
    return PolicySpec.from_spaces(obs, act, hidden)


def test_weight_count_matches_paper_sizes():
    # mo-walker2d-v5 (17 obs, 6 actions) and mo-humanoid-v5 (348 obs, 17 actions) bound the
    # paper's 142 to 1,521 decision variables with a 4-4-4 network.
    box = gym.spaces.Box
    walker = PolicySpec.from_spaces(box(-1, 1, (17,)), box(-1, 1, (6,)))
    humanoid = PolicySpec.from_spaces(box(-1, 1, (348,)), box(-0.4, 0.4, (17,)))
    assert walker.n_weights == 142
    assert humanoid.n_weights == 1521


def test_flat_round_trip_and_documented_layout():
    spec = spec_continuous(hidden=(3, 2))
    theta = np.arange(spec.n_weights, dtype=float)
    layers = spec.unflatten(theta)
    assert [w.shape for w, _ in layers] == [(5, 3), (3, 2), (2, 2)]
    # first layer's W is the first 15 entries in row-major order, then its 3 biases
    np.testing.assert_array_equal(layers[0][0], np.arange(15).reshape(5, 3))
    np.testing.assert_array_equal(layers[0][1], [15, 16, 17])
    np.testing.assert_array_equal(spec.flatten(layers), theta)
    batch = np.random.default_rng(0).normal(size=(4, spec.n_weights))
    np.testing.assert_array_equal(spec.flatten(spec.unflatten(batch)), batch)


def test_batched_forward_equals_per_policy_forward():
    spec = spec_continuous()
    rng = np.random.default_rng(1)
    weights = rng.uniform(-1, 1, (3, spec.n_weights))
    obs = rng.normal(size=(3, 7, 5))
    batched = spec.logits(spec.unflatten(weights), obs)
    for i in range(3):
        single = spec.logits(spec.unflatten(weights[i]), obs[i])
        # the same BLAS product per slice; atol for an entry that cancels to near 0, where a
        # kernel of another summation order would differ by ~1e-16 (values are O(1))
        np.testing.assert_allclose(batched[i], single, rtol=1e-12, atol=1e-12)
    # a hand-written forward pass of policy 0
    h = obs[0]
    for k, (w, b) in enumerate(spec.unflatten(weights[0])):
        h = h @ w + b
        h = np.tanh(h) if k < 3 else h
    np.testing.assert_allclose(batched[0], h, rtol=1e-12, atol=1e-12)


def test_continuous_actions_are_scaled_sigmoid_within_bounds():
    spec = spec_continuous()
    z = np.array([[0.0, 0.0], [-1e6, 1e6], [np.log(3.0), 0.0]])
    a = spec.actions(z)
    np.testing.assert_allclose(a[0], [0.0, 1.5])
    np.testing.assert_allclose(a[1], [-1.0, 3.0])
    np.testing.assert_allclose(a[2, 0], -1.0 + 2.0 * 0.75)


def test_discrete_actions_follow_softmax_probabilities():
    obs = gym.spaces.Box(-1, 1, (2,))
    spec = PolicySpec.from_spaces(obs, gym.spaces.Discrete(3))
    logits = np.log(np.array([0.2, 0.5, 0.3]))
    np.testing.assert_allclose(softmax(logits), [0.2, 0.5, 0.3])
    u = np.array([0.0, 0.19, 0.21, 0.69, 0.71, 0.999])
    np.testing.assert_array_equal(spec.actions(np.tile(logits, (6, 1)), u), [0, 0, 1, 1, 2, 2])
    draws = spec.actions(np.tile(logits, (20000, 1)), np.random.default_rng(0).random(20000))
    np.testing.assert_allclose(np.bincount(draws, minlength=3) / 20000, [0.2, 0.5, 0.3], atol=0.015)


def test_bad_architecture_is_a_user_error():
    with pytest.raises(UserError):
        spec_continuous(hidden=(4, 0))
    with pytest.raises(UserError):
        PolicySpec.from_spaces(gym.spaces.Discrete(3), gym.spaces.Discrete(2))
    with pytest.raises(UserError):
        spec_continuous().unflatten(np.zeros(3))


def test_clip_head_and_normaliser_layout():
    from dataclasses import replace

    base = spec_continuous()
    spec = replace(base, head="clip", obs_normalisation=True, obs_clip=2.0)
    assert spec.n_weights == base.n_weights + 2 * spec.obs_dim
    rng = np.random.default_rng(0)
    layers = base.unflatten(rng.normal(size=base.n_weights))
    mean, std = rng.normal(size=spec.obs_dim), rng.uniform(0.5, 2, spec.obs_dim)
    theta = spec.flatten(layers, (mean, std))
    for (w, b), (w2, b2) in zip(layers, spec.unflatten(theta), strict=True):
        np.testing.assert_array_equal(w, w2)
        np.testing.assert_array_equal(b, b2)
    np.testing.assert_array_equal(spec.normaliser(theta)[0], mean)
    obs = rng.normal(0, 10, (50, spec.obs_dim))
    z = spec.normalise(obs, spec.normaliser(theta))
    np.testing.assert_array_equal(z, np.clip((obs - mean) / std, -2, 2))
    logits = rng.normal(0, 3, (50, spec.action_dim))
    np.testing.assert_array_equal(
        spec.actions(logits), np.clip(logits, spec.action_low, spec.action_high)
    )
    assert PolicySpec.from_dict(spec.to_dict()) == spec


def test_the_paper_policy_is_written_as_before():
    spec = spec_continuous()
    assert set(spec.to_dict()) == {
        "obs_dim",
        "action_type",
        "action_dim",
        "hidden",
        "activation",
        "action_low",
        "action_high",
    }
    with pytest.raises(UserError, match="head"):
        PolicySpec(3, "continuous", 1, head="tanh")


def test_policies_fit_only_an_environment_with_their_observations_and_actions():
    box = gym.spaces.Box
    policies = spec_continuous(hidden=(3,))
    # the architecture may differ; the observations and actions may not
    policies.check_fits(spec_continuous(hidden=(8, 8)), "five-by-two")
    wider = PolicySpec.from_spaces(box(-1, 1, (6,)), box(-1, 1, (2,)))
    with pytest.raises(
        UserError,
        match="take 5 observations and give 2 continuous actions; wide has 6 and 2 continuous",
    ):
        policies.check_fits(wider, "wide")
    discrete = PolicySpec.from_spaces(box(-1, 1, (5,)), gym.spaces.Discrete(2))
    with pytest.raises(UserError, match="wide has 5 and 2 discrete"):
        policies.check_fits(discrete, "wide")
