"""The MORL problem: a pymoo Problem whose variables are policy weights.

Objectives inside pymoo are the *negated* mean vector returns (pymoo minimises); everything a
user sees elsewhere is in reward units, higher is better. Every evaluation goes through
:meth:`MORLProblem._evaluate`, the one place where evaluations, episodes and environment steps
are counted.

With a policy set-up other than the paper's (docs/algorithm.md, "Policy set-ups") the problem
also keeps what the searched weights alone do not say: the observation filter's running
statistics (:mod:`omopso_rl.core.normalisation`; fixed during a generation, updated by
:meth:`MORLProblem.end_generation`), and the alive-bonus shift of the training returns. pymoo
sees the shifted returns; :meth:`MORLProblem.returns_of` gives a member's returns in the
environment's own units, and :meth:`MORLProblem.policies_of` its weights with the statistics
it was evaluated under in front.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
from pymoo.core.problem import Problem

from ..core.envs import describe, healthy_objectives, objective_names
from ..core.normalisation import RunningStates
from ..core.run_settings import DEFAULTS, check_bounds
from ..core.seeding import call_seed
from . import Evaluation, EvaluationSettings, evaluate


def discounted_steps(lengths: np.ndarray, gamma: float) -> np.ndarray:
    """``sum(gamma ** t for t < L)`` for each episode length ``L``: what a shift of 1 per step
    takes from a return."""
    lengths = np.asarray(lengths, dtype=np.float64)
    if gamma == 1.0:
        return lengths
    return (1.0 - gamma**lengths) / (1.0 - gamma)


def _key(x: np.ndarray) -> bytes:
    return hashlib.blake2b(
        np.ascontiguousarray(x, dtype=np.float64).tobytes(), digest_size=16
    ).digest()


__all__ = ["MORLProblem", "check_bounds", "make_problem"]


class MORLProblem(Problem):
    """Policy search on one MO-Gymnasium environment (minimisation of negated returns)."""

    minimised = False  # a run records the returns, maximised: the negated objectives
    has_episodes = True  # a candidate is a policy, evaluated on episodes

    def __init__(
        self,
        settings: EvaluationSettings,
        bounds: tuple[float, float] = DEFAULTS.bounds,
        seed: int = 0,
    ) -> None:
        low, high = check_bounds(bounds)
        observation_space, action_space, n_objectives = describe(settings.env_id)
        self.settings = settings
        # the evaluated policies (with the filter on, each vector starts with its normaliser)
        self.policy_spec = replace(settings, policy=None).policy_spec(
            observation_space, action_space
        )
        self.objective_names = objective_names(settings.env_id, n_objectives)
        self.weight_bounds = (low, high)
        self.seed = int(seed)
        self.n_calls = 0
        self.n_evaluations = 0
        self.n_episodes = 0
        self.n_steps = 0
        self.n_diverged = 0
        # the policy set-up's state: the filter's statistics (versions: one per generation)
        # and, per evaluated weight vector, its evaluations (shifted and own returns, version)
        self.states = RunningStates(self.policy_spec.obs_dim) if settings.normalises else None
        self.normalisers: list[tuple[np.ndarray, np.ndarray]] = []
        if self.states is not None:
            self.normalisers.append(self.states.normaliser(settings.obs_std_floor))
        self._pending: list[Evaluation] = []
        self.shifted = healthy_objectives(settings.env_id) if settings.alive_shift else ()
        self._evaluated: dict[bytes, list[tuple[np.ndarray, np.ndarray, int]]] = {}
        n_var = self.policy_spec.n_weights - self.policy_spec.n_normaliser
        super().__init__(n_var=n_var, n_obj=n_objectives, xl=low, xu=high)

    @property
    def keeps_evaluations(self) -> bool:
        """Whether a member's returns or policy need more than its weights and pymoo's F."""
        return self.states is not None or bool(self.shifted)

    def _evaluate(self, X, out, *args, **kwargs) -> None:
        X = np.atleast_2d(X)
        seed = call_seed(self.seed, self.n_calls)
        self.n_calls += 1
        weights = X
        if self.states is not None:
            mean, std = self.normalisers[-1]
            weights = np.concatenate(
                [
                    np.broadcast_to(mean, (len(X), len(mean))),
                    np.broadcast_to(std, (len(X), len(std))),
                    X,
                ],
                axis=1,
            )
        result = evaluate(self.settings, weights, seed)
        self.n_evaluations += len(X)
        self.n_episodes += result.episodes
        self.n_steps += result.steps
        self.n_diverged += result.diverged
        own = result.mean_returns
        trained = self.training_returns(result)
        out["F"] = -trained
        if self.states is not None:
            self._pending.append(result)
        if self.keeps_evaluations:
            version = len(self.normalisers) - 1
            for x, f, g in zip(X, -trained, -own, strict=True):
                self._evaluated.setdefault(_key(x), []).append((f, g, version))

    def training_returns(self, result: Evaluation) -> np.ndarray:
        """(n_policies, n_objectives): the mean training returns, less the alive-bonus shift
        of every step on the objectives that carry the healthy reward (an episode that
        diverged keeps its return)."""
        if not self.shifted:
            return result.mean_returns
        assert result.lengths is not None and result.diverged_episodes is not None
        returns = result.returns.copy()
        taken = self.settings.alive_shift * discounted_steps(result.lengths, self.settings.gamma)
        taken = np.where(result.diverged_episodes, 0.0, taken)
        returns[..., list(self.shifted)] -= taken[..., None]
        return returns.mean(axis=1)

    def end_generation(self) -> None:
        """Merge the generation's states into the filter's statistics (none: unchanged); the
        next generation's evaluations see the new ones."""
        if self.states is None:
            return
        pending, self._pending = self._pending, []
        dim = self.policy_spec.obs_dim
        total, square = np.zeros(dim), np.zeros(dim)
        count = 0
        for result in pending:  # its calls in order, then policy by policy, episode by episode
            if result.state_counts is None or result.state_sums is None:
                continue
            assert result.state_squares is not None
            counts = result.state_counts.reshape(-1)
            sums = result.state_sums.reshape(-1, dim)
            squares = result.state_squares.reshape(-1, dim)
            for k in range(len(counts)):
                count += int(counts[k])
                total += sums[k]
                square += squares[k]
        if not count:
            return
        self.states.add(count, total, square)
        self.normalisers.append(self.states.normaliser(self.settings.obs_std_floor))

    def _evaluation_of(self, x: np.ndarray, f: np.ndarray):
        """The evaluation of ``x`` whose training objectives are ``f`` (else its last), and
        every evaluation of ``x``."""
        evaluations = self._evaluated.get(_key(x))
        if not evaluations:
            raise KeyError("a member this problem never evaluated")
        for evaluation in reversed(evaluations):
            if np.array_equal(evaluation[0], f):
                return evaluation, evaluations
        return evaluations[-1], evaluations

    def returns_of(self, F: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The minimised objectives ``F`` of members ``X`` in the environment's own units (no
        shift). A member whose F is one of its evaluations' takes that evaluation's own
        returns; one whose F is a mean of its evaluations (OMOPSO-RL+'s re-evaluations) adds
        back the mean of their shifts."""
        if not self.shifted:
            return F
        rows = []
        for x, f in zip(X, F, strict=True):
            (trained, own, _), evaluations = self._evaluation_of(x, f)
            if np.array_equal(trained, f):
                rows.append(own)
            else:
                rows.append(f + np.mean([e[1] - e[0] for e in evaluations], axis=0))
        return np.asarray(rows, dtype=np.float64).reshape(np.shape(F))

    def policies_of(self, F: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The weight vectors of ``policy_spec`` of members ``X`` (with objectives ``F``):
        with the filter on, the statistics of their evaluation in front of ``X``."""
        if self.states is None:
            return X
        rows = []
        for x, f in zip(X, F, strict=True):
            (_, _, version), _ = self._evaluation_of(x, f)
            mean, std = self.normalisers[version]
            rows.append(np.concatenate([mean, std, x]))
        return np.asarray(rows, dtype=np.float64).reshape(len(X), self.policy_spec.n_weights)

    def saved_settings(self) -> EvaluationSettings:
        """The settings that evaluate :meth:`policies_of`'s vectors as in training (their
        normalisers given, none recorded)."""
        if self.states is None:
            return self.settings
        return replace(self.settings, policy=self.policy_spec)

    def counts(self) -> dict[str, int]:
        """Evaluations, episodes, environment steps and diverged episodes so far."""
        return {
            "evaluations": self.n_evaluations,
            "episodes": self.n_episodes,
            "steps": self.n_steps,
            "diverged": self.n_diverged,
        }


def make_problem(
    env_id: str,
    hidden: tuple[int, ...] = DEFAULTS.hidden,
    episodes: int = DEFAULTS.episodes,
    bounds: tuple[float, float] = DEFAULTS.bounds,
    *,
    seed: int = 0,
    engine: str | None = None,
    workers: int = 1,
    max_episode_steps: int | None = None,
    activation: str = DEFAULTS.activation,
    gamma: float = DEFAULTS.gamma,
    observation_filter: str = DEFAULTS.observation_filter,
    obs_std_floor: float = DEFAULTS.obs_std_floor,
    alive_shift: float = DEFAULTS.alive_shift,
) -> MORLProblem:
    """A pymoo Problem for any registered MO-Gymnasium id (``n_var`` = number of searched
    weights)."""
    settings = EvaluationSettings.on(
        env_id,
        workers=workers,
        episodes=episodes,
        hidden=hidden,
        activation=activation,
        max_episode_steps=max_episode_steps,
        gamma=gamma,
        engine=engine,
        observation_filter=observation_filter,
        obs_std_floor=obs_std_floor,
        alive_shift=alive_shift,
    )
    return MORLProblem(settings, bounds=bounds, seed=seed)
