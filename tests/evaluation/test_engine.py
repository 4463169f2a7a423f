"""The fast engine returns what the reference MO-Gymnasium loop returns, episode by episode."""

import os
import re

import gymnasium as gym
import numpy as np
import pytest

from omopso_rl.core.envs import PAPER_ENVIRONMENTS, describe, episode_limit
from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.evaluation import DIVERGED_RETURN, EvaluationSettings, evaluate
from omopso_rl.evaluation.fast_engine import PopulationPolicy

# Step caps that keep each case short (None: the environment's own time limit).
CAPS = {
    "mo-reacher-v5": None,  # Discrete(9); truncated at its natural limit of 50 steps
    "mo-hopper-v5": 150,  # random policies fall: early terminations
    "mo-walker2d-v5": 150,
    "mo-ant-v5": 30,
    "mo-humanoid-v5": 60,
    "mo-halfcheetah-v5": 60,
    "mo-swimmer-v5": 60,  # truncated by max_episode_steps
}


def random_weights(env_id, n, seed=0, scale=1.0, hidden=(4, 4, 4)):
    observation_space, action_space, _ = describe(env_id)
    spec = PolicySpec.from_spaces(observation_space, action_space, hidden)
    return scale * np.random.default_rng(seed).uniform(-1, 1, (n, spec.n_weights))


def both_engines(env_id, weights, workers=1, seed=3, **kwargs):
    reference = evaluate(EvaluationSettings(env_id, engine="gym", **kwargs), weights, seed)
    fast = evaluate(
        EvaluationSettings(env_id, engine="fast", workers=workers, **kwargs), weights, seed
    )
    return reference, fast


def assert_same(reference, fast):
    np.testing.assert_allclose(fast.returns, reference.returns, rtol=1e-6, atol=0)
    np.testing.assert_allclose(fast.mean_returns, reference.mean_returns, rtol=1e-6, atol=0)
    assert (fast.steps, fast.diverged) == (reference.steps, reference.diverged)


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("env_id", PAPER_ENVIRONMENTS)
def test_same_returns_as_the_reference_on_the_paper_environments(env_id, workers):
    weights = random_weights(env_id, 3)
    reference, fast = both_engines(
        env_id, weights, workers, episodes=2, max_episode_steps=CAPS[env_id]
    )
    assert_same(reference, fast)
    assert np.all(reference.returns != 0)


def test_early_terminations_and_natural_time_limits_are_covered():
    weights = random_weights("mo-hopper-v5", 4)
    reference, fast = both_engines("mo-hopper-v5", weights, episodes=2)
    assert_same(reference, fast)
    assert fast.steps < 4 * 2 * 1000  # some hopper fell before the limit
    weights = random_weights("mo-reacher-v5", 2)
    reference, fast = both_engines("mo-reacher-v5", weights, workers=2, episodes=3)
    assert_same(reference, fast)
    assert fast.steps == 2 * 3 * episode_limit("mo-reacher-v5")
    weights = random_weights("mo-swimmer-v5", 2)
    reference, fast = both_engines("mo-swimmer-v5", weights, episodes=2, max_episode_steps=25)
    assert_same(reference, fast)
    assert fast.steps == 2 * 2 * 25


def test_discount_activation_and_architecture_are_honoured():
    weights = random_weights("mo-walker2d-v5", 3, seed=4, hidden=(8,))
    kwargs = dict(episodes=2, max_episode_steps=80, gamma=0.9, activation="relu", hidden=(8,))
    reference, fast = both_engines("mo-walker2d-v5", weights, workers=2, **kwargs)
    assert_same(reference, fast)


def _imported_policy(env_id, n, seed=0):
    """PGMORL-like policies: 64-64 tanh, clip head, each with its own observation normaliser."""
    from dataclasses import replace

    observation_space, action_space, _ = describe(env_id)
    spec = replace(
        PolicySpec.from_spaces(observation_space, action_space, (64, 64)),
        head="clip",
        obs_normalisation=True,
        obs_clip=3.0,
    )
    rng = np.random.default_rng(seed)
    weights = rng.normal(0, 0.4, (n, spec.n_weights))
    d = spec.obs_dim
    weights[:, d : 2 * d] = rng.uniform(0.2, 2.0, (n, d))  # standard deviations
    return spec, weights


@pytest.mark.parametrize(
    ("env_id", "cap"),
    [
        ("mo-halfcheetah-v5", 40),  # compiled kernel, Batch physics
        ("mo-hopper-v5", 80),  # early terminations: the stacks are compacted
        ("mo-ant-v5", 20),  # threaded physics
        ("mo-mountaincarcontinuous-v0", 40),  # real environment objects
    ],
)
@pytest.mark.slow
def test_clip_head_and_observation_normalisation_are_honoured(env_id, cap):
    spec, weights = _imported_policy(env_id, 5)
    reference, fast = both_engines(
        env_id, weights, workers=2, episodes=3, max_episode_steps=cap, policy=spec
    )
    assert_same(reference, fast)
    # the options change the returns: they are applied, not ignored
    plain = evaluate(
        EvaluationSettings(env_id, episodes=3, max_episode_steps=cap, hidden=(64, 64)),
        weights[:, spec.n_normaliser :],
        3,
    )
    assert not np.allclose(plain.returns, fast.returns)


def test_a_policy_for_other_spaces_is_refused():
    spec, weights = _imported_policy("mo-swimmer-v5", 1)
    with pytest.raises(UserError, match="observations"):
        evaluate(EvaluationSettings("mo-halfcheetah-v5", policy=spec), weights, 0)


def _register_variant(env_id, entry_point, **kwargs):
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=entry_point, max_episode_steps=1000, kwargs=kwargs)
    return env_id


def test_registration_kwargs_are_reproduced():
    # 0.3 is no float32: the healthy reward's cast must follow the environment's
    env_id = _register_variant(
        "test-hopper-kwargs-v5",
        "mo_gymnasium.envs.mujoco.hopper_v5:MOHopperEnv",
        healthy_reward=0.3,
        ctrl_cost_weight=0.01,
        healthy_z_range=(0.9, float("inf")),
        reset_noise_scale=0.05,
    )
    weights = random_weights(env_id, 3, seed=2)
    assert_same(*both_engines(env_id, weights, workers=2, episodes=2))
    assert_same(
        *both_engines(
            "mo-ant-2obj-v5", random_weights("mo-ant-2obj-v5", 2), episodes=1, max_episode_steps=20
        )
    )


@pytest.mark.parametrize("env_id", ["deep-sea-treasure-v0", "mo-mountaincar-v0", "mo-hopper-v4"])
def test_other_environments_use_the_generic_lockstep_path(env_id):
    # deep sea treasure: more episodes than the generic path keeps objects for at once
    weights = random_weights(env_id, 40 if env_id == "deep-sea-treasure-v0" else 3, seed=5)
    assert_same(*both_engines(env_id, weights, workers=2, episodes=2, max_episode_steps=60))


def _unstable_model(folder, xml, timestep):
    """The environment's model file with a huge timestep."""
    source = os.path.join(os.path.dirname(gym.__file__), "envs", "mujoco", "assets", xml)
    with open(source) as f:
        text = re.sub(r'timestep="[^"]*"', f'timestep="{timestep}"', f.read())
    path = os.path.join(folder, xml)
    with open(path, "w") as f:
        f.write(text)
    return path


@pytest.mark.parametrize(
    "name, module, xml, timestep",
    [
        ("hopper", "hopper_v5:MOHopperEnv", "hopper.xml", 1.0),
        ("halfcheetah", "half_cheetah_v5:MOHalfCheehtahEnv", "half_cheetah.xml", 2.0),
        ("ant", "ant_v5:MOAntEnv", "ant.xml", 2.0),
    ],
)
def test_diverging_simulations_end_with_the_diverged_return(name, module, xml, timestep, tmp_path):
    env_id = f"test-unstable-{name}-{tmp_path.name}-v5"
    _register_variant(
        env_id,
        f"mo_gymnasium.envs.mujoco.{module}",
        xml_file=_unstable_model(tmp_path, xml, timestep),
    )
    weights = random_weights(env_id, 4, seed=1, scale=1e3)
    reference, fast = both_engines(env_id, weights, workers=2, episodes=2, max_episode_steps=40)
    assert_same(reference, fast)
    assert fast.diverged > 0
    diverged = np.all(fast.returns == DIVERGED_RETURN, axis=2)
    assert diverged.sum() == fast.diverged
    assert np.all(np.isfinite(fast.returns))


def test_batched_forward_pass_is_the_single_policy_one():
    spec = PolicySpec(11, "continuous", 3, (4, 4), "tanh", (-1.0,) * 3, (1.0,) * 3)
    rng = np.random.default_rng(0)
    weights = rng.uniform(-1, 1, (5, spec.n_weights))
    policy_of_task = np.repeat(np.arange(5), 3)
    obs = rng.normal(size=(15, 11))
    population = PopulationPolicy(spec, weights, policy_of_task)
    # all tasks; 12 of them (finished rows stay in the stacks); 2 (the stacks are compacted)
    for tasks in (np.arange(15), np.delete(np.arange(15), [0, 5, 6]), np.array([4, 13])):
        expected = [spec.logits(spec.unflatten(weights[policy_of_task[k]]), obs[k]) for k in tasks]
        np.testing.assert_array_equal(population.logits(tasks, obs[tasks]), np.array(expected))


def test_an_empty_population_gives_empty_returns():
    for env_id in ("mo-hopper-v5", "deep-sea-treasure-v0"):
        reference, fast = both_engines(env_id, random_weights(env_id, 0), workers=2, episodes=2)
        assert fast.returns.shape == reference.returns.shape == (0, 2, describe(env_id)[2])
        assert fast.steps == reference.steps == 0


@pytest.mark.parametrize("direct_step", [True, False])
def test_a_mujoco_error_in_a_batch_step_is_raised(direct_step):
    # a model whose arena is too small for its contacts: MuJoCo fails within a few steps
    import mujoco
    import mujoco.batch

    from omopso_rl.evaluation.mujoco_direct import direct_family
    from omopso_rl.evaluation.physics import BatchPhysics

    family = direct_family("mo-hopper-v5")
    spec = mujoco.MjSpec.from_file(family.env.fullpath)
    spec.memory = 3000
    physics = BatchPhysics(spec.compile(), 4, 2, ())
    if not direct_step:  # the public Batch.step, the fallback
        physics._step = None
    ids = np.arange(4, dtype=np.int32)
    physics.reset(ids, np.tile(family.init_qpos, (4, 1)), np.zeros((4, family.model.nv)))
    with pytest.raises(mujoco.batch.SimulationError, match="out of memory"):
        for _ in range(50):
            physics.advance(ids, np.ones((4, family.model.nu)), family.frame_skip)
