"""PGMORL's budget and schedule (omopso_rl.algorithms.pgmorl_budget): no torch needed.

The rule of docs/pgmorl.md computed from a run's settings, and the environments and options
refused before a study starts; a real PGMORL run is tested in tests/algorithms/test_pgmorl.py.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from omopso_rl.algorithms import pgmorl_budget
from omopso_rl.core.errors import UserError
from omopso_rl.run.runner import RunSpec


def _spec(**changes) -> RunSpec:
    base = RunSpec(env_id="mo-halfcheetah-v5", algorithm="pgmorl")
    return replace(base, **changes)


def test_budget_is_the_omopso_run_upper_bound():
    spec = _spec(pop_size=20, generations=100, episodes=5)
    assert pgmorl_budget.budget(spec) == 20 * 101 * 5 * 1000
    capped = _spec(pop_size=10, generations=9, episodes=2, max_episode_steps=200)
    assert pgmorl_budget.budget(capped) == 10 * 10 * 2 * 200
    assert pgmorl_budget.budget(replace(capped, algorithm_options={"total_steps": 1234})) == 1234


def test_schedule_follows_the_rule_and_fits_the_budget():
    # the paper's budget: the reference shape, generations added while they fit
    big = _spec(pop_size=20, generations=100, episodes=5)
    schedule = pgmorl_budget.schedule_for(big)
    assert (schedule.steps_per_iteration, schedule.warmup_iterations) == (2048, 80)
    assert schedule.evolutionary_iterations == 20
    assert schedule.total_steps(1000, 5) <= pgmorl_budget.budget(big)
    longer = replace(schedule, generations=schedule.generations + 1)
    assert longer.total_steps(1000, 5) > pgmorl_budget.budget(big)
    # a smaller budget: shorter warm-up and generations in the 4:1 shape, two generations
    small = _spec(pop_size=20, generations=19, episodes=5, max_episode_steps=500)
    schedule = pgmorl_budget.schedule_for(small)
    assert schedule.steps_per_iteration == 2048 and schedule.generations == 2
    assert schedule.warmup_iterations == schedule.iterations - 2 * schedule.evolutionary_iterations
    assert 3 <= schedule.warmup_iterations / schedule.evolutionary_iterations <= 5
    assert schedule.total_steps(500, 5) <= pgmorl_budget.budget(small)
    # tiny: shorter iterations
    tiny = _spec(max_episode_steps=20, episodes=1, algorithm_options={"total_steps": 6000})
    schedule = pgmorl_budget.schedule_for(tiny)
    assert schedule.iterations == 6 and 8 <= schedule.steps_per_iteration < 2048
    assert schedule.total_steps(20, 1) <= 6000
    with pytest.raises(UserError, match="too small"):
        pgmorl_budget.schedule_for(replace(tiny, algorithm_options={"total_steps": 500}))


@pytest.mark.parametrize(
    ("env_id", "message"),
    [("mo-hopper-v5", "2-objective"), ("deep-sea-treasure-v0", "continuous")],
)
def test_unsupported_environments_are_refused(env_id, message):
    with pytest.raises(UserError, match=message):
        pgmorl_budget.check_settings(_spec(env_id=env_id))


def test_bad_options_are_refused():
    with pytest.raises(UserError, match="unknown option"):
        pgmorl_budget.check_settings(_spec(algorithm_options={"warmup": 3}))
    with pytest.raises(UserError, match="given whole"):
        pgmorl_budget.check_settings(_spec(algorithm_options={"generations": 3}))
    with pytest.raises(UserError, match="population"):
        pgmorl_budget.check_settings(_spec(algorithm_options={"population": 3}))
