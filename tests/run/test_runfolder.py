import json

import numpy as np
import pytest

from omopso_rl.core.errors import UserError
from omopso_rl.core.policies import PolicySpec
from omopso_rl.run.folder import RUN_FILES, RunRecord, find_runs, load_run, write_run
from omopso_rl.run.runner import draw_front


def make_record(k=3, seed=0):
    spec = PolicySpec(4, "continuous", 2, (3,), "tanh", (-1.0, -1.0), (1.0, 1.0))
    rng = np.random.default_rng(seed)
    front = rng.normal(size=(k, 2))
    history = {
        "generation": np.arange(3),
        "evaluations": np.array([5, 10, 15]),
        "episodes": np.array([10, 20, 30]),
        "steps": np.array([100, 200, 300]),
        "diverged": np.zeros(3, dtype=int),
        "wall_time_s": np.array([0.1, 0.2, 0.3]),
        "front_size": np.array([1, 2, k]),
    }
    config = {"env_id": "mo-swimmer-v5", "algorithm": "omopso", "seed": seed, "trial": None}
    return RunRecord(
        config=config,
        objective_names=["forward", "energy"],
        front=front,
        weights=rng.uniform(-1, 1, (k, spec.n_weights)),
        policy=spec,
        history=history,
        history_fronts={0: front[:1], 1: front[:2], 2: front},
    )


def test_round_trip(tmp_path):
    record = make_record()
    write_run(tmp_path / "run", record, figure=draw_front)
    loaded = load_run(tmp_path / "run")
    np.testing.assert_array_equal(loaded.front, record.front)
    np.testing.assert_array_equal(loaded.weights, record.weights)
    assert loaded.policy == record.policy
    assert loaded.objective_names == ["forward", "energy"]
    for key, column in record.history.items():
        np.testing.assert_array_equal(loaded.history[key], column)
    assert sorted(loaded.history_fronts) == [0, 1, 2]
    np.testing.assert_array_equal(loaded.history_fronts[1], record.front[:2])
    assert (tmp_path / "run" / "front.png").stat().st_size > 0
    assert find_runs(tmp_path) == [tmp_path / "run"]


def test_existing_folder_is_refused_unless_forced(tmp_path):
    write_run(tmp_path / "run", make_record(seed=0))
    with pytest.raises(UserError, match="already exists"):
        write_run(tmp_path / "run", make_record(seed=1))
    assert load_run(tmp_path / "run").config["seed"] == 0
    write_run(tmp_path / "run", make_record(seed=1), force=True)
    assert load_run(tmp_path / "run").config["seed"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_failed_write_leaves_nothing_and_keeps_the_old_folder(tmp_path):
    write_run(tmp_path / "run", make_record(seed=0))
    broken = make_record(seed=1)
    broken.history = {}  # makes writing history.csv fail half-way
    with pytest.raises(KeyError):
        write_run(tmp_path / "run", broken, force=True)
    assert load_run(tmp_path / "run").config["seed"] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["missing", "truncated_csv", "bad_json", "bad_npz", "mismatch"])
def test_corrupt_folders_give_one_line_errors(tmp_path, damage):
    folder = write_run(tmp_path / "run", make_record())
    if damage == "missing":
        (folder / "history.csv").unlink()
    elif damage == "truncated_csv":
        text = (folder / "front.csv").read_text()
        (folder / "front.csv").write_text(text[: len(text) // 2])
    elif damage == "bad_json":
        (folder / "config.json").write_text("{not json")
    elif damage == "bad_npz":
        (folder / "policies.npz").write_bytes(b"garbage")
    elif damage == "mismatch":
        config = json.loads((folder / "config.json").read_text())
        del config["env_id"]
        (folder / "config.json").write_text(json.dumps(config))
    with pytest.raises(UserError) as error:
        load_run(folder)
    assert "\n" not in str(error.value)
    assert str(folder) in str(error.value)


def test_missing_folder(tmp_path):
    with pytest.raises(UserError, match="no such directory"):
        load_run(tmp_path / "nothing")
    assert set(RUN_FILES) >= {"config.json", "front.csv", "policies.npz"}
