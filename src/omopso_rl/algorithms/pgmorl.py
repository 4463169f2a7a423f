"""PGMORL (Xu et al., ICML 2020) from morl-baselines, as an algorithm of omopso-rl.

PGMORL is not a pymoo Algorithm: morl-baselines trains its population of PPO agents itself.
:func:`run` runs it at the environment-step budget of the OMOPSO-RL run with the same
settings and returns an ordinary :class:`~omopso_rl.runfolder.RunRecord`, whose policies are
PGMORL's actors written as :class:`~omopso_rl.policies.PolicySpec` policies (two tanh hidden
layers, a linear output clipped to the action bounds, each policy's own observation
normalisation): our engines evaluate and reload them like any other run's. The budget rule,
the schedule scaling and what is and is not deterministic are in docs/pgmorl.md.

morl-baselines and torch are imported only here, only when a PGMORL run starts (the optional
extra ``omopso-rl[morl]``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import time
from dataclasses import asdict, dataclass, replace
from importlib.metadata import PackageNotFoundError, version

import gymnasium as gym
import numpy as np

from .. import envs
from ..archive import non_dominated
from ..errors import UserError
from ..evaluation import EvaluationSettings, evaluate
from ..heldout import evaluate_held_out
from ..pairing import avoided_calls, evaluation_basis, pairing_entry
from ..policies import PolicySpec
from ..runfolder import HISTORY_COLUMNS, RunRecord, place_held_out
from ..seeding import call_seed, derive_seed, evaluation_seed

MORL_BASELINES_VERSION = "1.3.0"
INSTALL_HINT = (
    "pgmorl needs the optional extra: pip install 'omopso-rl[morl]' && "
    f"pip install --no-deps morl-baselines=={MORL_BASELINES_VERSION} (docs/pgmorl.md)"
)

# PGMORL's sizes: 6 agents by default (its 6 warm-up weights, delta_weight 0.2) on 4 vector
# envs, each policy evaluation 5 episodes (MOPolicy.policy_eval's default).
POP_SIZE = 6
NUM_ENVS = 4
EVAL_EPISODES = 5
OBS_CLIP = 10.0  # PGMORL clips the normalised observation to [-10, 10]


@dataclass(frozen=True)
class Schedule:
    """PGMORL's schedule: iterations of ``NUM_ENVS * steps_per_iteration`` steps per agent."""

    steps_per_iteration: int
    warmup_iterations: int
    evolutionary_iterations: int
    generations: int  # evolutionary generations after the warm-up
    population: int = POP_SIZE  # PGMORL's agents

    @property
    def iterations(self) -> int:
        return self.warmup_iterations + self.generations * self.evolutionary_iterations

    @property
    def rounds(self) -> int:
        """Evaluation rounds: the initial one, after the warm-up, after each generation."""
        return self.generations + 2

    @property
    def training_steps(self) -> int:
        return self.population * NUM_ENVS * self.steps_per_iteration * self.iterations

    def evaluation_steps(self, limit: int, episodes: int) -> int:
        """At most: PGMORL's own evaluations and ours, every agent at every round."""
        return self.rounds * self.population * (EVAL_EPISODES + episodes) * limit

    def total_steps(self, limit: int, episodes: int) -> int:
        """An upper bound of the run's environment steps (training steps are exact)."""
        return self.training_steps + self.evaluation_steps(limit, episodes)


# morl-baselines' defaults and its HalfCheetah example (5e6 steps): 80 warm-up iterations of
# 2048 steps per env, then generations of 20 iterations; 5e6 steps give 2 generations.
REFERENCE = Schedule(
    steps_per_iteration=2048, warmup_iterations=80, evolutionary_iterations=20, generations=2
)
# The smallest schedule of the shrunk reference shape (4 warm-up, 2 generations of 1).
SMALLEST = Schedule(
    steps_per_iteration=8, warmup_iterations=4, evolutionary_iterations=1, generations=2
)

# Per-step lower bounds of the rewards, for PGMORL's ``origin`` (its performance buffer
# drops a policy below the origin in every objective) and its hypervolume reference point:
# energy is -sum(a^2) at the action bounds; the other objectives are velocities or heights.
_FLOOR = -10.0


def check(spec) -> None:
    """Raise a one-line UserError unless ``spec`` can run as PGMORL (before any job starts)."""
    describe_env(spec.env_id)
    unknown = sorted(set(spec.algorithm_options) - set(OPTIONS))
    if unknown:
        raise UserError(
            f"unknown option {', '.join(map(repr, unknown))} for algorithm 'pgmorl'; "
            f"known: {', '.join(sorted(OPTIONS))}"
        )
    options = dict(spec.algorithm_options)
    origin = options.get("origin")
    if origin is not None and (
        not isinstance(origin, (list, tuple))
        or len(origin) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    ):
        raise UserError(f"pgmorl option origin must be a list of 2 numbers, got {origin!r}")
    total = options.get("total_steps")
    if total is not None and (not isinstance(total, int) or isinstance(total, bool) or total < 1):
        raise UserError(f"pgmorl option total_steps must be a positive integer, got {total!r}")
    population = options.get("population", POP_SIZE)
    if not isinstance(population, int) or isinstance(population, bool) or population < 4:
        raise UserError(
            f"pgmorl option population must be an integer >= 4 (its predictor fits 4 neighbours), got {population!r}"
        )
    discount = options.get("discount", 0.995)
    if not isinstance(discount, (int, float)) or not 0.0 < discount <= 1.0:
        raise UserError(f"pgmorl option discount must lie in (0, 1], got {discount!r}")
    schedule_for(spec)
    for module in ("torch", "morl_baselines", "wandb"):
        if importlib.util.find_spec(module) is None:
            raise UserError(INSTALL_HINT)


# option -> what it sets (docs/pgmorl.md)
OPTIONS = {
    "total_steps": "the step budget (default: the equivalent OMOPSO-RL run's, see budget())",
    "origin": "PGMORL's origin and hypervolume reference point (default: origin())",
    "discount": "PGMORL's own discount factor (PPO and its selection; default 0.995)",
    "population": "PGMORL's agents (default 6; its weight spacing is 1 / (population - 1))",
    # a schedule given whole replaces the rule; it must fit the budget
    "steps_per_iteration": "steps per vector env and iteration",
    "warmup_iterations": "iterations of the warm-up",
    "evolutionary_iterations": "iterations of each generation",
    "generations": "evolutionary generations",
}
SCHEDULE_OPTIONS = (
    "steps_per_iteration",
    "warmup_iterations",
    "evolutionary_iterations",
    "generations",
)


def describe_env(env_id: str) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The spaces of ``env_id``, refused unless PGMORL handles it (2 objectives, Box actions)."""
    observation_space, action_space, n_objectives = envs.describe(env_id)
    if not isinstance(action_space, gym.spaces.Box) or not isinstance(
        observation_space, gym.spaces.Box
    ):
        raise UserError(
            f"pgmorl needs continuous (Box) observations and actions; {env_id} has "
            f"{type(action_space).__name__} actions"
        )
    if n_objectives != 2:
        raise UserError(
            f"pgmorl is run on 2-objective environments; {env_id} has {n_objectives} objectives"
        )
    return observation_space, action_space


def limit_of(spec) -> int:
    limit = envs.episode_limit(spec.env_id, spec.max_episode_steps)
    if limit is None:
        raise UserError(f"pgmorl needs an episode limit; {spec.env_id} has none: set one")
    return int(limit)


def budget(spec) -> int:
    """Environment steps of the OMOPSO-RL run with the same settings, at most.

    ``pop_size * (generations + 1) * episodes * episode limit``: every evaluation of that run
    is ``episodes`` episodes of at most ``limit`` steps. Environments without termination
    (mo-halfcheetah, mo-swimmer) always run to the limit, so there it is the exact figure.
    """
    total = spec.algorithm_options.get("total_steps")
    if total is not None:
        return int(total)
    return spec.pop_size * (spec.generations + 1) * spec.episodes * limit_of(spec)


def schedule_for(spec) -> Schedule:
    """PGMORL's schedule for the budget of ``spec`` (the rule of docs/pgmorl.md).

    Evaluation steps (PGMORL's and ours) are reserved first. With room for the reference
    schedule, generations are added as morl-baselines does for a larger budget; with less,
    the warm-up and generation lengths shrink in the reference proportions (4:1, two
    generations); below 6 iterations, the iterations get shorter.
    """
    limit, episodes = limit_of(spec), spec.episodes
    steps = budget(spec)
    options = spec.algorithm_options
    population = int(options.get("population", POP_SIZE))
    reference = replace(REFERENCE, population=population)
    smallest = replace(SMALLEST, population=population)
    per_iteration = population * NUM_ENVS * REFERENCE.steps_per_iteration

    def fits(schedule: Schedule) -> bool:
        return schedule.total_steps(limit, episodes) <= steps

    given = [key for key in SCHEDULE_OPTIONS if key in options]
    if given:
        if len(given) != len(SCHEDULE_OPTIONS):
            raise UserError(
                f"pgmorl: a schedule is given whole ({', '.join(SCHEDULE_OPTIONS)}), "
                f"got only {', '.join(given)}"
            )
        values = {key: options[key] for key in SCHEDULE_OPTIONS}
        if not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in values.values()
        ):
            raise UserError(f"pgmorl schedule options must be positive integers, got {values}")
        schedule = Schedule(population=population, **values)
        if not fits(schedule):
            raise UserError(
                f"pgmorl: the given schedule needs up to {schedule.total_steps(limit, episodes)} "
                f"steps, over the budget of {steps}"
            )
        return schedule

    if fits(reference):
        schedule = reference
        while fits(replace(schedule, generations=schedule.generations + 1)):
            schedule = replace(schedule, generations=schedule.generations + 1)
        return schedule
    room = steps - reference.evaluation_steps(limit, episodes)
    iterations = room // per_iteration if room > 0 else 0
    if iterations >= 6:
        generation = max(
            1, round(iterations * REFERENCE.evolutionary_iterations / REFERENCE.iterations)
        )
        return replace(
            reference,
            warmup_iterations=iterations - 2 * generation,
            evolutionary_iterations=generation,
        )
    n = room // (population * NUM_ENVS * smallest.iterations) if room > 0 else 0
    if n < smallest.steps_per_iteration:
        raise UserError(
            f"a step budget of {steps} is too small for pgmorl on {spec.env_id} "
            f"(at least {smallest.total_steps(limit, episodes)} steps with episodes of "
            f"{limit} steps)"
        )
    return replace(smallest, steps_per_iteration=int(n))


def minibatches(schedule: Schedule) -> int:
    """PGMORL's 32 minibatches per PPO epoch, fewer for short iterations (at least 8 samples
    each: PPO normalises advantages within a minibatch)."""
    return max(1, min(32, NUM_ENVS * schedule.steps_per_iteration // 8))


def origin(spec, discount: float) -> np.ndarray:
    """PGMORL's default origin: the discounted return of the worst per-step rewards.

    Energy (``-sum(a^2)``) at its bound at the action limits, every other objective (a
    velocity or a height) at -10 per step, summed over a whole episode with PGMORL's
    discount, so that every policy lies above it.
    """
    _, action_space = describe_env(spec.env_id)
    names = envs.objective_names(spec.env_id, 2)
    bound = np.maximum(np.abs(action_space.low), np.abs(action_space.high))
    energy = -float(np.sum(bound**2))
    horizon = float(np.sum(discount ** np.arange(limit_of(spec))))
    return np.array([(energy if n == "energy" else _FLOOR) * horizon for n in names])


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
    from gymnasium.wrappers.utils import update_mean_var_count_from_moments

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

    def __init__(self, spec, policy: PolicySpec, budget_steps: int, progress) -> None:
        self.spec = spec
        self.policy = policy
        self.budget_steps = budget_steps
        self.progress = progress
        # the job's evaluation settings; its own architecture (``policy``) replaces the MLP
        self.settings = EvaluationSettings.of(
            spec, spec.env_id, workers=spec.workers, policy=policy
        )
        self.seed = evaluation_seed(evaluation_basis(spec))  # our calls' seeds, as a MORLProblem's
        self.ours = _Counts()
        self.known: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.history: dict[str, list[float]] = {name: [] for name in HISTORY_COLUMNS}
        self.fronts: dict[int, np.ndarray] = {}
        self.front = np.empty((0, 2))
        self.weights = np.empty((0, policy.n_weights))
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
        keep = non_dominated(-returns)
        self.front, self.weights = returns[keep], thetas[keep]
        self.fronts[self.round] = self.front
        self.round += 1
        row = {
            "generation": self.round - 1,
            **self.counts(algo),
            "wall_time_s": time.perf_counter() - self.start,
            "front_size": len(self.front),
        }
        for name in HISTORY_COLUMNS:
            self.history[name].append(row[name])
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


def run(spec, progress=None) -> RunRecord:
    """Run morl-baselines' PGMORL for ``spec`` and return its record (docs/pgmorl.md)."""
    check(spec)
    from ..runner import new_config, package_versions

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
    recorder = _Recorder(spec, policy, steps, progress)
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
    config = {
        **new_config(spec),  # the run's settings as every run records them
        "engine": recorder.settings.engine,
        # the job's settings, as for every job of a study; the policies' own architecture
        # (64-64, clip head, observation normalisation) is "policy"
        "hidden": list(spec.hidden),
        "activation": spec.activation,
        "bounds": list(spec.bounds),
        "objective_names": envs.objective_names(spec.env_id, 2),
        "n_var": policy.n_weights,
        "policy": policy.to_dict(),
        "pgmorl": {
            "budget_steps": steps,
            "schedule": asdict(schedule),
            "training_steps": schedule.training_steps,
            "num_envs": NUM_ENVS,
            "discount": discount,
            "origin": [float(v) for v in start],
            "seed": seed,
            "net_arch": net_arch,
        },
        "versions": {**package_versions(), **_versions()},
        "evaluation_calls": recorder.round,  # ours: one per round (held-out seeds avoid them)
    }
    if spec.trial_seed is not None:  # its own networks: only the episodes are shared
        config["paired"] = pairing_entry(spec, False, recorder.round)
    held_out = None
    if spec.held_out_episodes:
        result = evaluate_held_out(
            recorder.settings,
            recorder.weights,
            run_seed=evaluation_basis(spec),
            training_calls=recorder.round,
            episodes=spec.held_out_episodes,
            avoid_calls=avoided_calls(spec, recorder.round),
        )
        config = place_held_out(config, result.info)
        held_out = result.returns
    return RunRecord(
        config=config,
        objective_names=config["objective_names"],
        front=recorder.front,
        weights=recorder.weights,
        policy=policy,
        history={k: np.asarray(v) for k, v in recorder.history.items()},
        history_fronts=recorder.fronts,
        held_out=held_out,
    )


def _versions() -> dict[str, str]:
    found = {}
    for name in ("torch", "morl-baselines"):
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "unknown"
    return found
