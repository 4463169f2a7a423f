"""A foreign adapter for the tests (tests/algorithms/test_registry.py): random search over policy vectors.

It trains on its own, as PGMORL does, without any optional package: each generation draws
``pop_size`` policies uniformly in the run's bounds (a paired trial's shared population first),
evaluates them with our engine under the run layer's settings and seeds, and keeps the
non-dominated ones; it returns its raw result for the run layer to record.
"""

from __future__ import annotations

import numpy as np

from omopso_rl.algorithms.adapter import RunContext, SearchResult
from omopso_rl.core.dominance import non_dominated_mask
from omopso_rl.core.envs import describe, objective_names
from omopso_rl.core.errors import UserError
from omopso_rl.core.seeding import call_seed, derive_seed
from omopso_rl.evaluation import evaluate
from omopso_rl.run.folder import HISTORY_COLUMNS


def check(spec) -> None:
    if spec.algorithm_options:
        raise UserError("random-search takes no options")


def train(spec, context: RunContext) -> SearchResult:
    check(spec)
    assert context.evaluation is not None
    observation_space, action_space, n_obj = describe(spec.env_id)
    policy = context.evaluation.policy_spec(observation_space, action_space)
    xl = np.full(policy.n_weights, float(spec.bounds[0]))
    xu = np.full(policy.n_weights, float(spec.bounds[1]))
    rng = np.random.default_rng(derive_seed(spec.seed, "random search"))
    history: dict[str, list] = {name: [] for name in HISTORY_COLUMNS}
    fronts = {}
    X = np.empty((0, policy.n_weights))
    F = np.empty((0, n_obj))
    episodes = steps = 0
    for generation in range(spec.generations + 1):
        if generation == 0 and context.initial_population is not None:
            drawn = context.initial_population(xl, xu)
        else:
            drawn = xl + rng.random((spec.pop_size, policy.n_weights)) * (xu - xl)
        result = evaluate(context.evaluation, drawn, call_seed(context.evaluation_seed, generation))
        episodes, steps = episodes + result.episodes, steps + result.steps
        X, F = np.vstack([X, drawn]), np.vstack([F, result.mean_returns])
        keep = non_dominated_mask(-F)
        X, F = X[keep], F[keep]
        fronts[generation] = F
        row = {
            "generation": generation,
            "evaluations": (generation + 1) * spec.pop_size,
            "episodes": episodes,
            "steps": steps,
            "diverged": 0,
            "wall_time_s": 0.0,
            "front_size": len(F),
        }
        for name in HISTORY_COLUMNS:
            history[name].append(row[name])
        if context.progress is not None:
            context.progress(row)
    return SearchResult(
        objective_names=objective_names(spec.env_id, n_obj),
        front=F,
        weights=X,
        policy=policy,
        history={k: np.asarray(v) for k, v in history.items()},
        history_fronts=fronts,
        evaluation=context.evaluation,
        evaluation_calls=spec.generations + 1,
        shared_population=context.initial_population is not None,
        entries={"random_search": {"draws": (spec.generations + 1) * spec.pop_size}},
    )
