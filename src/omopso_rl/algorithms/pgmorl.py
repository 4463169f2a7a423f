"""PGMORL (Xu et al., ICML 2020) from morl-baselines, as an algorithm of omopso-rl.

PGMORL is not a pymoo Algorithm: morl-baselines trains its population of PPO agents itself.
This module is its foreign adapter (:mod:`omopso_rl.algorithms.adapter`): :func:`train` runs
it at the environment-step budget of the OMOPSO-RL run with the same settings
(:mod:`omopso_rl.algorithms.pgmorl_budget`) and returns its raw result, whose policies are
PGMORL's actors written as :class:`~omopso_rl.core.policies.PolicySpec` policies (two tanh hidden
layers, a linear output clipped to the action bounds, each policy's own observation
normalisation): our engines evaluate and reload them like any other run's, and the run layer
records them like any other run's. The budget rule, the schedule scaling and what is and is
not deterministic are in docs/pgmorl.md.

morl-baselines and torch are imported only here, only when a PGMORL run starts (the optional
extra ``omopso-rl[morl]``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import time
from dataclasses import asdict, dataclass, replace

import gymnasium as gym
import numpy as np
from gymnasium.wrappers.utils import update_mean_var_count_from_moments

from ..core import envs
from ..core.dominance import non_dominated_mask
from ..core.errors import UserError
from ..core.policies import PolicySpec
from ..core.seeding import call_seed, derive_seed
from ..core.versions import installed_versions
from ..evaluation import EvaluationSettings, evaluate
from .adapter import Progress, RunContext, SearchResult
from .pgmorl_budget import (
    NUM_ENVS,
    budget,
    check_settings,
    describe_env,
    limit_of,
    minibatches,
    origin,
    schedule_for,
)

MORL_BASELINES_VERSION = "1.3.0"
INSTALL_HINT = (
    "pgmorl needs the optional extra: pip install 'omopso-rl[morl]' && "
    f"pip install --no-deps morl-baselines=={MORL_BASELINES_VERSION} (docs/pgmorl.md)"
)

OBS_CLIP = 10.0  # PGMORL clips the normalised observation to [-10, 10]


def check(spec) -> None:
    """Raise a one-line UserError unless ``spec`` can run as PGMORL (before any job starts)."""
    check_settings(spec)
    for module in ("torch", "morl_baselines", "wandb"):
        if importlib.util.find_spec(module) is None:
            raise UserError(INSTALL_HINT)


def _training_id(env_id: str, limit: int) -> str:
    """An id of ``env_id`` whose time limit is ``limit`` (PGMORL builds its envs from ids)."""
    registered = gym.registry[env_id]
    if registered.max_episode_steps == limit:
        return env_id
    capped = f"omopso_rl/{registered.name}-T{limit}-v{registered.version}"
    if capped not in gym.registry:
        gym.register(
            id=capped,
            entry_point=registered.entry_point,
            reward_threshold=registered.reward_threshold,
            nondeterministic=registered.nondeterministic,
            max_episode_steps=limit,
            order_enforce=registered.order_enforce,
            disable_env_checker=registered.disable_env_checker,
            kwargs=dict(registered.kwargs),
        )
    return capped


def training_normaliser(vector_env) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of the observation normalisers of PGMORL's training envs, pooled.

    Each of its vector envs normalises with its own running statistics; their pooled
    moments (gymnasium's parallel update) are the normaliser of all the agents' experience.
    """
    mean = var = count = None
    epsilon = 1e-8
    for env in vector_env.envs:
        wrapper = env
        while not isinstance(wrapper, gym.wrappers.NormalizeObservation):
            wrapper = wrapper.env
        rms, epsilon = wrapper.obs_rms, wrapper.epsilon
        if mean is None:
            mean, var, count = (np.asarray(rms.mean, np.float64), np.asarray(rms.var), rms.count)
        else:
            mean, var, count = update_mean_var_count_from_moments(
                mean, var, count, np.asarray(rms.mean, np.float64), rms.var, rms.count
            )
    return np.asarray(mean, np.float64), np.sqrt(np.asarray(var, np.float64) + epsilon)


class TrainingNormalisation(gym.ObservationWrapper):
    """Observations normalised as in PGMORL's training envs now (frozen for each episode)."""

    def __init__(self, env: gym.Env, source) -> None:
        super().__init__(env)
        self.source = source
        self.observation_space = gym.spaces.Box(
            -OBS_CLIP, OBS_CLIP, env.observation_space.shape, np.float32
        )
        self.mean, self.std = source()

    def reset(self, **kwargs):
        self.mean, self.std = self.source()
        return super().reset(**kwargs)

    def observation(self, observation):
        z = (np.asarray(observation, np.float64) - self.mean) / self.std
        return np.float32(np.clip(z, -OBS_CLIP, OBS_CLIP))


class StepCounter(gym.Wrapper):
    """Counts the steps and episodes of PGMORL's own policy evaluations."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = self.episodes = 0

    def step(self, action):
        result = self.env.step(action)
        self.steps += 1
        self.episodes += bool(result[2] or result[3])
        return result


def policy_vector(agent, spec: PolicySpec, normaliser) -> np.ndarray:
    """The flat weight vector (docs/run-folder.md) of a PGMORL agent's deterministic actor."""
    import torch

    modules = list(agent.networks.actor_mean)
    linear = [m for m in modules if isinstance(m, torch.nn.Linear)]
    hidden = [m for m in modules if not isinstance(m, torch.nn.Linear)]
    if not all(isinstance(m, torch.nn.Tanh) for m in hidden) or len(linear) != len(spec.hidden) + 1:
        raise RuntimeError(f"unexpected PGMORL actor {agent.networks.actor_mean}")
    layers = [
        (
            m.weight.detach().cpu().numpy().astype(np.float64).T,
            m.bias.detach().cpu().numpy().astype(np.float64),
        )
        for m in linear
    ]
    return spec.flatten(layers, normaliser)


@dataclass
class _Counts:
    evaluations: int = 0
    episodes: int = 0
    steps: int = 0
    diverged: int = 0


class _Recorder:
    """What a run records at each of PGMORL's evaluation rounds (history and fronts)."""

    def __init__(
        self, settings: EvaluationSettings, seed: int, budget_steps: int, progress: Progress | None
    ) -> None:
        assert settings.policy is not None, "our engine's settings with PGMORL's policies"
        self.settings = settings
        self.policy: PolicySpec = settings.policy
        self.seed = seed  # our calls' seeds, as a MORLProblem's
        self.budget_steps = budget_steps
        self.progress = progress
        self.ours = _Counts()
        self.known: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.history: dict[str, list[float]] = {}  # the columns of history.csv
        self.fronts: dict[int, np.ndarray] = {}
        self.front = np.empty((0, 2))
        self.weights = np.empty((0, self.policy.n_weights))
        self.start = time.perf_counter()
        self.round = 0

    def counts(self, algo) -> dict:
        """Evaluations, episodes and steps so far: PGMORL's training and evaluations, and ours."""
        training_episodes = sum(int(getattr(e, "episode_count", 0)) for e in algo.env.envs)
        own = algo.omopso_eval_env
        return {
            "evaluations": self.round * len(algo.agents) + self.ours.evaluations,
            "episodes": training_episodes + own.episodes + self.ours.episodes,
            "steps": int(algo.global_step) + own.steps + self.ours.steps,
            "diverged": self.ours.diverged,
        }

    def iteration(self, algo) -> None:
        if self.progress is not None:
            self.progress(
                {
                    "generation": self.round,
                    **self.counts(algo),
                    "wall_time_s": time.perf_counter() - self.start,
                    "front_size": len(self.front),
                    "budget_steps": self.budget_steps,
                }
            )

    def evaluated(self, algo, pgmorl_evaluations: list) -> None:
        """After PGMORL evaluated its agents: evaluate them here, update the front."""
        normaliser = training_normaliser(algo.env)
        weights = np.stack([policy_vector(a, self.policy, normaliser) for a in algo.agents])
        result = evaluate(self.settings, weights, call_seed(self.seed, self.round))
        self.ours.evaluations += len(weights)
        self.ours.episodes += result.episodes
        self.ours.steps += result.steps
        self.ours.diverged += result.diverged
        for value, theta, returns in zip(
            pgmorl_evaluations, weights, result.mean_returns, strict=True
        ):
            self.known[tuple(np.asarray(value).tolist())] = (theta, returns)
        members = [self.known[tuple(np.asarray(e).tolist())] for e in algo.archive.evaluations]
        thetas = np.stack([m[0] for m in members])
        returns = np.stack([m[1] for m in members])
        keep = non_dominated_mask(-returns)
        self.front, self.weights = returns[keep], thetas[keep]
        self.fronts[self.round] = self.front
        self.round += 1
        row = {
            "generation": self.round - 1,
            **self.counts(algo),
            "wall_time_s": time.perf_counter() - self.start,
            "front_size": len(self.front),
        }
        for name, value in row.items():
            self.history.setdefault(name, []).append(value)
        if self.progress is not None:
            self.progress({**row, "budget_steps": self.budget_steps})


def _recording_pgmorl() -> type:
    """morl-baselines' PGMORL, reporting its rounds and iterations to a recorder."""
    from morl_baselines.multi_policy.pgmorl.pgmorl import PGMORL

    for name in ("_PGMORL__eval_all_agents", "_PGMORL__train_all_agents"):
        if not hasattr(PGMORL, name):
            raise UserError(f"pgmorl needs morl-baselines {MORL_BASELINES_VERSION}: {INSTALL_HINT}")

    class RecordingPGMORL(PGMORL):
        recorder: _Recorder

        def _PGMORL__eval_all_agents(self, eval_env, evaluations_before_train, *args, **kwargs):
            super()._PGMORL__eval_all_agents(eval_env, evaluations_before_train, *args, **kwargs)
            self.recorder.evaluated(self, evaluations_before_train)

        def _PGMORL__train_all_agents(self, *args, **kwargs):
            super()._PGMORL__train_all_agents(*args, **kwargs)
            self.recorder.iteration(self)

    return RecordingPGMORL


@contextlib.contextmanager
def _deterministic_torch(seed: int):
    """Seeded, deterministic, single-threaded torch for the run; settings restored after."""
    import torch

    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    state = torch.random.get_rng_state()
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
        torch.random.set_rng_state(state)


def train(spec, context: RunContext) -> SearchResult:
    """Run morl-baselines' PGMORL for ``spec`` and return its raw result (docs/pgmorl.md):
    the front of its archive in our engine's returns, each round's front and the counts."""
    check(spec)
    assert context.evaluation is not None, "PGMORL trains on environments"
    os.environ.setdefault("WANDB_MODE", "disabled")  # never used (log=False); never contacted
    PGMORL = _recording_pgmorl()
    observation_space, action_space = describe_env(spec.env_id)
    options = dict(spec.algorithm_options)
    discount = float(options.get("discount", 0.995))
    limit = limit_of(spec)
    schedule = schedule_for(spec)
    steps = budget(spec)
    start = np.asarray(options["origin"], float) if "origin" in options else origin(spec, discount)
    seed = derive_seed(spec.seed, "pgmorl")
    net_arch = [64, 64]
    policy = replace(
        PolicySpec.from_spaces(observation_space, action_space, tuple(net_arch), "tanh"),
        head="clip",
        obs_normalisation=True,
        obs_clip=OBS_CLIP,
    )
    settings = replace(context.evaluation, policy=policy)
    recorder = _Recorder(settings, context.evaluation_seed, steps, context.progress)
    with (
        _deterministic_torch(seed),
        open(os.devnull, "w") as quiet,
        contextlib.redirect_stdout(quiet),
    ):
        algo = PGMORL(
            env_id=_training_id(spec.env_id, limit),
            origin=start,
            num_envs=NUM_ENVS,
            pop_size=schedule.population,
            delta_weight=1.0 / (schedule.population - 1),
            warmup_iterations=schedule.warmup_iterations,
            steps_per_iteration=schedule.steps_per_iteration,
            evolutionary_iterations=schedule.evolutionary_iterations,
            num_minibatches=minibatches(schedule),
            gamma=discount,
            seed=seed,
            log=False,
            net_arch=net_arch,
            device="cpu",
        )
        algo.recorder = recorder
        eval_env = envs.make_env(spec.env_id, spec.max_episode_steps)
        eval_env = StepCounter(
            TrainingNormalisation(
                gym.wrappers.ClipAction(eval_env), lambda: training_normaliser(algo.env)
            )
        )
        eval_env.reset(seed=derive_seed(seed, "evaluation episodes"))
        algo.omopso_eval_env = eval_env
        try:
            algo.train(total_timesteps=schedule.training_steps, eval_env=eval_env, ref_point=start)
        except ValueError as error:  # e.g. a non-finite policy output in PPO
            message = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise UserError(f"PGMORL failed on {spec.env_id}: {message}") from None
        finally:
            algo.env.close()
            eval_env.close()
    return SearchResult(
        objective_names=envs.objective_names(spec.env_id, 2),
        front=recorder.front,
        weights=recorder.weights,
        policy=policy,
        history={k: np.asarray(v) for k, v in recorder.history.items()},
        history_fronts=recorder.fronts,
        evaluation=settings,
        evaluation_calls=recorder.round,  # ours: one per round (held-out seeds avoid them)
        shared_population=False,  # its own networks: a paired trial shares only the episodes
        entries={
            "pgmorl": {
                "budget_steps": steps,
                "schedule": asdict(schedule),
                "training_steps": schedule.training_steps,
                "num_envs": NUM_ENVS,
                "discount": discount,
                "origin": [float(v) for v in start],
                "seed": seed,
                "net_arch": net_arch,
            }
        },
        versions=installed_versions(("torch", "morl-baselines")),
    )
