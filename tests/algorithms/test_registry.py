"""The registry's entries, and a foreign adapter's run: its raw result recorded by the run layer.

The adapter is tests/random_adapter.py, a real algorithm that trains on its own (random search
with our engine) on the stub environment, whose returns are known exactly.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from pymoo.core.algorithm import Algorithm

from omopso_rl.algorithms import registry
from omopso_rl.algorithms.names import DISPLAY_NAMES, display_name
from omopso_rl.algorithms.registry import ALGORITHMS, Entry, lookup, population_algorithms
from omopso_rl.core.dominance import non_dominated_mask
from omopso_rl.core.errors import UserError
from omopso_rl.evaluation import EvaluationSettings, evaluate
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.paired_trials import initial_population
from omopso_rl.run.runner import RunSpec, run


def test_the_display_names_table_lists_the_registry_in_its_order():
    assert list(DISPLAY_NAMES) == list(ALGORITHMS)


def test_every_entry_is_a_factory_or_an_adapter():
    for name, entry in ALGORITHMS.items():
        assert isinstance(entry, Entry) and entry.name == name == entry.folder
        assert display_name(name) == entry.display != ""
        assert (entry.factory is None) != (entry.adapter is None)
        if entry.factory is not None:
            assert callable(registry.resolve_factory(entry.factory))
    assert lookup("pgmorl").trains_on_its_own and "pgmorl" not in population_algorithms()
    assert not lookup("nsga2").trains_on_its_own and "nsga2" in population_algorithms()
    for fields in ({}, {"factory": "a:b", "adapter": "c"}):
        with pytest.raises(ValueError, match="exactly one"):
            Entry("x", "X", **fields)


def test_an_algorithm_outside_the_table_is_an_entry_of_its_own():
    name = "omopso_rl.algorithms.baselines:make_nsga2"
    entry = lookup(name)
    assert (entry.display, entry.factory, entry.adapter) == (name, name, None)
    assert entry.folder == "omopso_rl.algorithms.baselines_make_nsga2"
    assert isinstance(entry.build(4, 2), Algorithm)
    with pytest.raises(UserError, match="unknown algorithm 'nope'"):
        lookup("nope")
    with pytest.raises(UserError, match="trains on its own; it is no pymoo Algorithm"):
        lookup("pgmorl").build(6, 2)
    with pytest.raises(UserError, match="not a whole-run adapter"):
        entry.load_adapter()
    with pytest.raises(UserError, match="pgmorl trains on environments"):
        RunSpec(env_id="zdt1", algorithm="pgmorl").check_settings()


@pytest.fixture
def random_search(monkeypatch):
    entry = Entry("random-search", "Random search", adapter="random_adapter")
    monkeypatch.setitem(ALGORITHMS, entry.name, entry)
    return entry.name


def _spec(name, **changes):
    settings = dict(pop_size=4, generations=2, episodes=1, seed=3, held_out_episodes=2)
    return RunSpec(env_id="stub-continuous-v0", algorithm=name, **{**settings, **changes})


def test_a_foreign_adapter_run_is_recorded_as_every_run(random_search, tmp_path):
    rows = []
    spec = _spec(random_search)
    spec.check_settings()  # the adapter's check(spec) through the registry
    with pytest.raises(UserError, match="takes no options"):
        _spec(random_search, algorithm_options={"x": 1}).check_settings()
    record = run(spec, progress=rows.append)
    config = record.config
    assert [r["generation"] for r in rows] == [0, 1, 2]
    # config.json as the population loop's: the job's settings, the adapter's own entry after
    # "policy", no "warnings" (the adapter has no such check), our evaluation calls
    keys = list(config)
    assert keys[keys.index("policy") + 1 : keys.index("policy") + 3] == [
        "random_search",
        "versions",
    ]
    assert config["random_search"] == {"draws": 12} and "warnings" not in config
    assert config["evaluation_calls"] == 3 and "paired" not in config
    assert config["hidden"] == [4, 4, 4] and config["n_var"] == record.weights.shape[1]
    # the held-out evaluation of the final policies: the stub's returns are exact (5 steps of
    # reward [1, a]), so held-out returns equal the training returns
    assert config["held_out"]["episodes"] == 2 and config["held_out"]["training_calls"] == 3
    np.testing.assert_array_equal(record.held_out, record.front)
    assert np.all(record.front[:, 0] == 5.0)
    write_run(tmp_path / "run", record)
    again = load_run(tmp_path / "run")
    np.testing.assert_array_equal(again.front, record.front)
    np.testing.assert_array_equal(again.held_out, record.held_out)


def test_a_paired_adapter_starts_from_the_trial_population(random_search):
    spec = _spec(random_search, trial_seed=17)
    record = run(spec)
    assert record.config["paired"]["initial_population"] == "shared"
    assert record.config["paired"]["avoided_calls"] == (2 + 1) * 4
    # its first front is the non-dominated set of the trial's population
    n = record.weights.shape[1]
    X = initial_population(17, 4, np.full(n, -1.0), np.full(n, 1.0))
    settings = EvaluationSettings(env_id="stub-continuous-v0", episodes=1)
    F = evaluate(settings, X, 0).mean_returns
    expected = F[non_dominated_mask(-F)]
    got = record.history_fronts[0]
    assert sorted(map(tuple, got)) == sorted(map(tuple, expected))
    # the held-out episodes are the trial's, whatever algorithm runs it
    omopso = run(_spec("omopso", trial_seed=17))
    assert record.config["held_out"]["seed"] == omopso.config["held_out"]["seed"]


def test_pgmorl_adapter_imports_without_torch():
    code = (
        "import sys, omopso_rl.algorithms.pgmorl, omopso_rl.algorithms.pgmorl_budget;"
        "assert 'torch' not in sys.modules and 'morl_baselines' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
