"""diagnostics.csv: what each generation of a search did, for every algorithm."""

import csv

import numpy as np
import pytest

from omopso_rl.run.diagnostics import DIAGNOSTICS, population_spread
from omopso_rl.run.folder import load_run, write_run
from omopso_rl.run.runner import RunSpec, run

OMOPSO_ONLY = (
    "archive_size",
    "leaders",
    "mean_abs_velocity",
    "at_bounds",
    "personal_best_replaced",
    "moved_kept",
)


def test_the_spread_is_the_rms_distance_to_the_mean_per_weight():
    X = np.array([[0.0, 0.0], [2.0, 0.0]])  # each row 1 from the mean in the first weight
    assert population_spread(X) == pytest.approx(np.sqrt(0.5))
    assert np.isnan(population_spread(np.empty((0, 3))))


def _rows(folder):
    with open(folder / "diagnostics.csv", newline="") as handle:
        return list(csv.reader(handle))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["omopso", "omopso-bb", "nsga2"])
def test_every_run_records_its_generations(tmp_path, algorithm):
    spec = RunSpec(
        env_id="mo-hopper-v5",
        algorithm=algorithm,
        seed=3,
        pop_size=6,
        generations=3,
        episodes=2,
        max_episode_steps=40,
        held_out_episodes=0,
    )
    folder = write_run(tmp_path / algorithm, run(spec))
    header, *rows = _rows(folder)
    assert header == ["generation", *DIAGNOSTICS] and len(rows) == 4
    history = load_run(folder).history
    steps, episodes = np.diff(history["steps"], prepend=0), np.diff(history["episodes"], prepend=0)
    for generation, (row, s, e) in enumerate(zip(rows, steps, episodes, strict=True)):
        values = dict(zip(DIAGNOSTICS, row[1:], strict=True))
        # the generation's own episodes: its steps over its episodes, as history.csv counts them
        assert float(values["mean_episode_length"]) == pytest.approx(s / e)
        assert 0 < float(values["population_spread"]) < 1
        swarm = algorithm.startswith("omopso")
        # the initial swarm has moved nothing yet: no personal best replaced, no particle kept
        recorded = OMOPSO_ONLY[:4] if generation == 0 else OMOPSO_ONLY
        assert all((values[k] != "") == swarm for k in recorded)
        assert generation > 0 or all(values[k] == "" for k in OMOPSO_ONLY[4:])
    if algorithm == "omopso":  # the paper's swarm moves every particle, every generation
        assert all(float(row[-1]) == 1.0 for row in rows[1:])
