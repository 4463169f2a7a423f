"""A study split into shards (``--shard I/N``), each into its own folder, then merged with
``--reuse`` into one folder whose runs are those of the whole study, and reported."""

from __future__ import annotations

import argparse
import textwrap

import pytest
from serial_executor import SerialExecutor

from omopso_rl.cli import main
from omopso_rl.commands.study import shard_of
from omopso_rl.core.errors import UserError
from omopso_rl.study import load_study, run_study, shard_jobs

STUDY = """
[study]
name = "sharded"
seed = 5
environments = ["zdt1", "zdt2"]
algorithms = ["omopso", "nsga2"]
trials = 2

[run]
pop_size = 4
generations = 2
"""
# --reuse copies runs of environments (a test problem's run is decided by fewer settings)
ENVIRONMENT_STUDY = """
[study]
name = "sharded"
seed = 5
environments = ["mo-swimmer-v5"]
algorithms = ["omopso", "nsga2"]
trials = 2

[run]
pop_size = 4
generations = 1
episodes = 1
max_episode_steps = 20
held_out_episodes = 1
"""


def test_the_shards_share_out_every_job_once(tmp_path):
    source = tmp_path / "s.toml"
    source.write_text(textwrap.dedent(STUDY))
    jobs = load_study(source).jobs()
    shards = [shard_jobs(jobs, (i, 3)) for i in range(3)]
    assert sorted(j.seed for s in shards for j in s) == sorted(j.seed for j in jobs)
    assert len(jobs) == 8 and len({j.seed for j in jobs}) == 8
    assert [len(s) for s in shards] == [3, 3, 2]
    assert shard_jobs(jobs, None) == jobs
    with pytest.raises(UserError, match="0 <= I < N"):
        shard_jobs(jobs, (3, 3))


@pytest.mark.parametrize("text", ["1/0", "2/2", "-1/2", "1", "a/b"])
def test_a_bad_shard_is_refused(text):
    with pytest.raises(argparse.ArgumentTypeError):
        shard_of(text)
    assert shard_of("1/4") == (1, 4)


def test_shards_merged_give_the_whole_studys_runs(tmp_path, capsys):
    source = tmp_path / "s.toml"
    source.write_text(textwrap.dedent(ENVIRONMENT_STUDY))
    study = load_study(source)
    for i in range(2):
        result = run_study(
            study, tmp_path / f"shard{i}", quiet=True, executor=SerialExecutor(), shard=(i, 2)
        )
        assert result.ok and len(result.completed) == 2
    whole = run_study(study, tmp_path / "whole", quiet=True, executor=SerialExecutor())
    merged = run_study(
        study,
        tmp_path / "merged",
        quiet=True,
        executor=SerialExecutor(),
        reuse=[tmp_path / "shard0", tmp_path / "shard1"],
    )
    assert len(merged.reused) == 4  # every run copied, none run again
    for folder in sorted((tmp_path / "whole" / "runs").glob("*/*/trial_*")):
        name = folder.relative_to(tmp_path / "whole")
        for file in ("front.csv", "held_out.csv", "history_fronts.csv", "policies.npz"):
            assert (folder / file).read_bytes() == (tmp_path / "merged" / name / file).read_bytes()
    assert whole.ok
    assert main(["report", str(tmp_path / "merged"), "--out", str(tmp_path / "report")]) == 0
