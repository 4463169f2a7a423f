"""PGMORL from morl-baselines: its actors in our engines, a real run (budget: test_pgmorl_budget.py).

These tests need the optional extra (``make test`` installs it); without it they are skipped.
"""

from __future__ import annotations

import csv
import socket
import subprocess
import sys
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from omopso_rl.algorithms import pgmorl
from omopso_rl.core.errors import UserError
from omopso_rl.core.seeding import episode_reset_seed
from omopso_rl.evaluation import EvaluationSettings, evaluate
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.held_out import add_held_out
from omopso_rl.run.runner import RunSpec, run

pytestmark = pytest.mark.morl  # needs the optional `morl` extra (torch, morl-baselines)

torch = pytest.importorskip("torch")
pytest.importorskip("morl_baselines")


def _spec(**changes) -> RunSpec:
    base = RunSpec(env_id="mo-halfcheetah-v5", algorithm="pgmorl")
    return replace(base, **changes)


def test_a_study_refuses_an_environment_pgmorl_cannot_run(tmp_path):
    from omopso_rl.study import build_study

    data = {
        "study": {
            "seed": 0,
            "environments": ["mo-swimmer-v5", "mo-hopper-v5"],
            "algorithms": ["omopso", "pgmorl"],
            "trials": 1,
        }
    }
    with pytest.raises(UserError, match="mo-hopper-v5 has 3 objectives"):
        build_study(data, "s.toml")
    data["study"]["environments"] = ["mo-swimmer-v5"]
    assert build_study(data, "s.toml").algorithms == ("omopso", "pgmorl")
    with pytest.raises(UserError, match="no pymoo Algorithm"):
        from omopso_rl.algorithms.registry import make_algorithm

        make_algorithm("pgmorl", 6, 2)


def _actor(env, scale: float, seed: int):
    """morl-baselines' own PGMORL network, its output layer scaled so that actions clip."""
    from morl_baselines.single_policy.ser.mo_ppo import MOPPONet

    torch.manual_seed(seed)
    net = MOPPONet(env.observation_space.shape, env.action_space.shape, 2, [64, 64])
    with torch.no_grad():
        net.actor_mean[-1].weight.mul_(scale)
    return net


class _Deterministic:
    """A PGMORL agent acting by its actor's mean (morl-baselines' eval() samples)."""

    gamma = 1.0

    def __init__(self, net):
        self.net = net

    def eval(self, obs, w):
        with torch.no_grad():
            return self.net.actor_mean(torch.as_tensor(obs).double()[None])[0].numpy()


class _Float64Normalisation(gym.wrappers.NormalizeObservation):
    """PGMORL's observation normalisation (gymnasium's wrapper) without its float32 cast.

    morl-baselines runs its network and observations in float32, the engines in float64; a
    last-bit difference in an action grows along the trajectory, and which float32 kernels the
    CPU's BLAS picks decides where those last bits fall (compared in float32, swimmer's returns
    agreed to 1e-3 on one machine and not on another). With the network cast to double and the
    observations left in float64, the two loops differ only in the summation order of their
    matrix products (torch's kernels against numpy's), a relative 1e-16 where float32 rounds
    at 6e-8. While small, the growth is linear in the initial difference: float32 gave 5e-3 on
    swimmer's 150 steps and under 1e-3 on halfcheetah's 15 (whose contacts separate the
    trajectories after about 20), so float64 gives about 1e-11; the 1e-7 tolerance leaves a
    factor of 1e4 (on this machine both are in fact bit-identical).
    """

    def observation(self, observation):
        return (observation - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)


class _SeededReset(gym.Wrapper):
    """Resets with a fixed seed (eval_mo calls reset() without one)."""

    def __init__(self, env, seed):
        super().__init__(env)
        self.seed = seed

    def reset(self, **kwargs):
        return self.env.reset(seed=self.seed)


@pytest.mark.parametrize(("env_id", "limit"), [("mo-swimmer-v5", 150), ("mo-halfcheetah-v5", 15)])
def test_engines_give_pgmorl_evaluation_returns(env_id, limit):
    """Our engines' returns of a PGMORL actor equal morl-baselines' own evaluation loop
    (eval_mo, undiscounted) on PGMORL's wrappers with frozen statistics, same start state."""
    from morl_baselines.common.evaluation import eval_mo

    seed = 11
    env = gym.make(env_id, max_episode_steps=limit)
    net = _actor(env, scale=300.0, seed=3).double()  # like with like: see _Float64Normalisation
    rng = np.random.default_rng(0)
    mean = rng.normal(0, 0.5, env.observation_space.shape)
    var = rng.uniform(0.5, 4.0, env.observation_space.shape)
    # PGMORL's wrapper stack (mo_ppo.make_env), statistics frozen, in float64
    wrapped = _Float64Normalisation(gym.wrappers.ClipAction(env))
    wrapped.update_running_mean = False
    wrapped.obs_rms.mean, wrapped.obs_rms.var = mean, var
    wrapped = gym.wrappers.TransformObservation(
        wrapped, lambda obs: np.clip(obs, -10, 10), wrapped.observation_space
    )
    _, _, expected, _ = eval_mo(
        _Deterministic(net), _SeededReset(wrapped, episode_reset_seed(seed, 0)), w=np.ones(2)
    )

    _, action_space = pgmorl.describe_env(env_id)
    observation_space = env.observation_space
    from omopso_rl.core.policies import PolicySpec

    policy = replace(
        PolicySpec.from_spaces(observation_space, action_space, (64, 64)),
        head="clip",
        obs_normalisation=True,
        obs_clip=10.0,
    )
    agent = type("Agent", (), {"networks": net})()
    theta = pgmorl.policy_vector(agent, policy, (mean, np.sqrt(var + 1e-8)))
    for engine in ("gym", "fast"):
        settings = EvaluationSettings(
            env_id=env_id, episodes=1, max_episode_steps=limit, engine=engine, policy=policy
        )
        ours = evaluate(settings, theta[None], seed).mean_returns[0]
        np.testing.assert_allclose(ours, expected, rtol=1e-7, atol=1e-7)


def test_policy_vector_reproduces_the_actor():
    env = gym.make("mo-halfcheetah-v5")
    # in double, like our network: in float32 the difference would be torch's rounding, which
    # depends on the CPU's kernels (see _Float64Normalisation)
    net = _actor(env, scale=100.0, seed=5).double()
    from omopso_rl.core.policies import PolicySpec

    policy = replace(
        PolicySpec.from_spaces(env.observation_space, env.action_space, (64, 64)),
        head="clip",
        obs_normalisation=True,
        obs_clip=10.0,
    )
    rng = np.random.default_rng(1)
    mean, std = rng.normal(size=17), rng.uniform(0.1, 3.0, 17)
    theta = pgmorl.policy_vector(type("A", (), {"networks": net})(), policy, (mean, std))
    obs = rng.normal(0, 5, (200, 17))
    z = np.clip((obs - mean) / std, -10, 10)
    with torch.no_grad():
        expected = np.clip(net.actor_mean(torch.as_tensor(z)).numpy(), -1, 1)
    layers = policy.unflatten(theta)
    ours = policy.actions(policy.logits(layers, policy.normalise(obs, policy.normaliser(theta))))
    assert (np.abs(ours) == 1.0).mean() > 0.1  # the clip head is exercised
    # pre-activations of a few hundred at most, rounded at 1e-16 relative: 1e-10 is safe
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-10)


RUN_OPTIONS = {
    "total_steps": 4000,
    "population": 4,
    "steps_per_iteration": 16,
    "warmup_iterations": 3,
    "evolutionary_iterations": 2,
    "generations": 1,
}


def _run_command(out, seed=3):
    return [
        sys.executable,
        "-m",
        "omopso_rl",
        "run",
        "--env",
        "mo-swimmer-v5",
        "--algorithm",
        "pgmorl",
        "--pop-size",
        "10",
        "--generations",
        "4",
        "--episodes",
        "1",
        "--max-episode-steps",
        "20",
        *[arg for k, v in RUN_OPTIONS.items() for arg in ("--option", f"{k}={v}")],
        "--seed",
        str(seed),
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(out),
    ]


@pytest.mark.slow
def test_real_pgmorl_run_is_complete_reloadable_and_repeatable(tmp_path, monkeypatch):
    """Two real PGMORL runs with the same seed, one here and one by the CLI in parallel:
    complete folders, the same front, steps within the budget and shown as progress, no
    network contact, and `omopso-rl evaluate` reloads the policies."""
    first, second = tmp_path / "a", tmp_path / "b"
    other = subprocess.Popen(_run_command(second), stderr=subprocess.PIPE)

    def refuse(*args, **kwargs):  # any contact (wandb is imported, never used) fails the run
        raise AssertionError(f"network contact: {args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    rows = []
    spec = RunSpec(
        env_id="mo-swimmer-v5",
        algorithm="pgmorl",
        pop_size=10,
        generations=4,
        episodes=1,
        seed=3,
        max_episode_steps=20,
        algorithm_options=dict(RUN_OPTIONS),
    )
    write_run(first, run(spec, progress=rows.append))
    monkeypatch.undo()
    # morl-baselines went in without pycddlib: PGMORL never imports it
    assert not [name for name in sys.modules if name == "cdd" or name.startswith("cdd.")]
    _, err = other.communicate(timeout=300)
    assert other.returncode == 0, err.decode()[-2000:]
    assert (first / "front.csv").read_bytes() == (second / "front.csv").read_bytes()
    assert (first / "history_fronts.csv").read_bytes() == (
        second / "history_fronts.csv"
    ).read_bytes()
    record = load_run(first)
    assert record.policy.head == "clip" and record.policy.obs_normalisation
    assert record.policy.hidden == (64, 64)
    assert record.config["hidden"] == [4, 4, 4]  # the job's setting, as for the other jobs
    steps = record.history["steps"]
    assert np.all(np.diff(steps) > 0) and steps[-1] <= 4000
    assert list(record.history["generation"]) == [0, 1, 2]  # initial, warm-up, 1 generation
    assert record.config["pgmorl"]["training_steps"] == 4 * 4 * 16 * 5
    assert len(record.front) == record.history["front_size"][-1] >= 1
    np.testing.assert_array_equal(record.history_fronts[2], record.front)
    assert all(r["budget_steps"] == 4000 for r in rows) and rows[-1]["steps"] == steps[-1]
    # held-out returns, as every run has them, and `held-out` on the folder gives the same
    assert record.held_out.shape == record.front.shape
    assert (first / "held_out.csv").read_bytes() == (second / "held_out.csv").read_bytes()
    before = (first / "held_out.csv").read_bytes()
    assert add_held_out(second, episodes=3, force=True)
    assert add_held_out(second, episodes=10, force=True)
    assert (second / "held_out.csv").read_bytes() == before
    assert len(rows) > len(steps)  # every PPO iteration is shown, not only the rounds
    out = tmp_path / "eval.csv"
    done = subprocess.run(
        [sys.executable, "-m", "omopso_rl", "evaluate", str(first), "--episodes", "2"]
        + ["--workers", "1", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    with open(out) as handle:
        table = list(csv.reader(handle))
    assert table[0] == ["policy", "forward", "energy"] and len(table) == len(record.front) + 1
    returns = np.array([r[1:] for r in table[1:]], dtype=float)
    settings = EvaluationSettings(
        env_id="mo-swimmer-v5", episodes=2, max_episode_steps=20, engine="gym", policy=record.policy
    )
    np.testing.assert_allclose(evaluate(settings, record.weights, 0).mean_returns, returns)
