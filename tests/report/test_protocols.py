"""Numbers comparable across studies: the absolute HV at declared reference points, the
discounted held-out returns, the report's protocols and its protocol table.

The study parts run real (tiny) studies on deep-sea-treasure-v0; the check against
morl-baselines' own ``hypervolume``, ``expected_utility`` and ``equally_spaced_weights`` is
skipped where the ``morl`` extra is not installed.
"""

from __future__ import annotations

import csv
import json
import shutil
import textwrap
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
from cli_checks import cli, one_line
from pymoo.indicators.hv import HV

from omopso_rl.analysis.indicators import (
    absolute_hypervolume,
    expected_utility,
    hypervolume,
    non_dominated_points,
    utility_weights,
)
from omopso_rl.analysis.reference_points import declared_point, parse_ref_point, table
from omopso_rl.cli import main
from omopso_rl.core.envs import OBJECTIVE_NAMES, describe
from omopso_rl.core.errors import UserError
from omopso_rl.core.testproblems import TEST_PROBLEMS, n_objectives
from omopso_rl.evaluation import evaluate
from omopso_rl.run.folder import DISCOUNTED_FILE, HELD_OUT_FILE, load_run
from omopso_rl.run.held_out import reset_seeds

try:
    from morl_baselines.common.evaluation import policy_evaluation_mo
    from morl_baselines.common.performance_indicators import expected_utility as morl_eum
    from morl_baselines.common.performance_indicators import hypervolume as morl_hv
    from morl_baselines.common.weights import equally_spaced_weights
except ImportError:  # the optional `morl` extra
    morl_eum = morl_hv = equally_spaced_weights = policy_evaluation_mo = None

needs_morl = pytest.mark.skipif(morl_hv is None, reason="morl-baselines is not installed")
DOCS = Path(__file__).resolve().parents[2] / "docs"


# -- the absolute HV -------------------------------------------------------------------------


def test_absolute_hv_by_hand():
    front = np.array([[3.0, 1.0], [1.0, 2.0]])
    # boxes above (0, 0): 3 x 1 plus 1 x (2 - 1)
    assert absolute_hypervolume(front, [0.0, 0.0]) == pytest.approx(4.0, abs=1e-12)
    # the reference point moves with the units: -1 adds a strip on each side
    assert absolute_hypervolume(front, [-1.0, -1.0]) == pytest.approx(4 * 2 + 2 * 1, abs=1e-12)
    # points that do not dominate the reference point add nothing; none at all score 0
    assert absolute_hypervolume(np.array([[5.0, -3.0]]), [0.0, 0.0]) == 0.0
    assert absolute_hypervolume(np.empty((0, 2)), [0.0, 0.0]) == 0.0


def test_absolute_hv_equals_pymoo():
    rng = np.random.default_rng(3)
    for m in (2, 3, 4):
        points = rng.normal(scale=20.0, size=(30, m))
        ref = np.full(m, -25.0)
        expected = HV(ref_point=-ref)(-points)
        assert absolute_hypervolume(points, ref) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "ref, message",
    [([0.0, np.nan], "not finite"), ([0.0, np.inf], "not finite"), ([[0.0, 0.0]], "one vector")],
)
def test_absolute_hv_refuses_a_bad_reference_point(ref, message):
    with pytest.raises(ValueError, match=message):
        absolute_hypervolume(np.array([[1.0, 1.0]]), ref)
    with pytest.raises(ValueError, match="3 values, not 2|objectives"):
        absolute_hypervolume(np.array([[1.0, 1.0]]), [0.0, 0.0, 0.0])


def test_the_normalised_hv_refuses_a_reference_point():
    """A point where a front is expected gave 1.0 for every front: now it is refused."""
    front = np.array([[3.0, 1.0], [1.0, 2.0]])
    with pytest.raises(ValueError, match="absolute_hypervolume"):
        hypervolume(front, np.array([0.0, 0.0]))
    three = np.array([[3.0, 0.0], [2.0, 2.0], [0.0, 3.0]])  # a reference front still works
    assert hypervolume(three, three) == pytest.approx(4 / 9)


# -- the shipped table -----------------------------------------------------------------------


def test_the_table_gives_every_known_environment_a_sourced_point():
    rows = table()
    for env in OBJECTIVE_NAMES:
        m = describe(env)[2]
        for family in ("morl-baselines", "pgmorl"):
            point, source = rows[(env, family)]
            assert len(point) == m and np.isfinite(point).all() and source, (env, family)
            assert declared_point(env, family, m)[1] == source
    for problem in TEST_PROBLEMS:
        point, source = rows[(problem, "any")]
        assert len(point) == n_objectives(problem) and source
        assert declared_point(problem, "morl-baselines", len(point))[1] == source
    assert rows[("mo-halfcheetah-v5", "morl-baselines")][0] == (-100.0, -100.0)
    assert rows[("mo-hopper-v5", "morl-baselines")][0] == (-100.0, -100.0, -100.0)


def test_the_rule_for_an_environment_the_table_does_not_hold():
    point, source = declared_point("mo-lunar-lander-v3", "morl-baselines", 4)
    assert point.tolist() == [-100.0] * 4 and source.startswith("rule")
    point, source = declared_point("mo-lunar-lander-v3", "pgmorl", 4)
    assert point.tolist() == [-10.0 * 1000] * 4 and "1000 steps" in source


def test_a_ref_point_is_parsed_or_refused_in_one_line():
    env, point = parse_ref_point("mo-swimmer-v5=-100,-100.5")
    assert env == "mo-swimmer-v5" and point.tolist() == [-100.0, -100.5]
    for text, fragment in [
        ("mo-swimer-v5=1,2", "unknown environment"),
        ("mo-swimmer-v5=1,nan", "not finite"),
        ("mo-swimmer-v5=1,inf", "not finite"),
        ("mo-swimmer-v5=1,x", "numbers"),
        ("mo-swimmer-v5", "ENV=v1,v2"),
    ]:
        with pytest.raises(UserError, match=fragment):
            parse_ref_point(text)


# -- morl-baselines' own functions on the committed PGMORL runs -------------------------------


@needs_morl
def test_hv_and_eum_equal_morl_baselines_on_the_committed_pgmorl_runs():
    folders = sorted((DOCS / "pgmorl-paper-swimmer-study" / "runs").glob("*/pgmorl/trial_*"))
    assert folders
    ref = np.array([-100.0, -100.0])
    weights = equally_spaced_weights(2, 50)
    for folder in folders:
        front = non_dominated_points(load_run(folder).held_out)
        assert absolute_hypervolume(front, ref) == pytest.approx(
            morl_hv(ref, list(front)), rel=1e-9, abs=1e-9
        )
        assert expected_utility(front) == pytest.approx(
            morl_eum(list(front), weights_set=weights), rel=1e-9
        )
    np.testing.assert_allclose(utility_weights(2), np.array(weights), rtol=0, atol=1e-9)


class PolicyAgent:
    """One saved policy as morl-baselines' evaluation loop wants an agent: ``eval(obs, w)``
    gives the action (a continuous head is deterministic, so ``w`` is not needed) and
    ``gamma`` is the discount of the discounted returns it accumulates."""

    def __init__(self, spec, theta: np.ndarray, gamma: float):
        self.spec, self.gamma = spec, gamma
        self.layers, self.normaliser = spec.unflatten(theta), spec.normaliser(theta)

    def eval(self, obs, w):
        return self.spec.actions(
            self.spec.logits(self.layers, self.spec.normalise(np.ravel(obs), self.normaliser))
        )


class SeededResets(gym.Wrapper):
    """Resets with the held-out episodes' seeds in turn: morl-baselines' ``eval_mo`` calls
    ``env.reset()`` without a seed, so this is how its loop meets the same episodes."""

    def __init__(self, env, seeds: list[int]):
        super().__init__(env)
        self.seeds = iter(seeds)

    def reset(self, **kwargs):
        return self.env.reset(seed=next(self.seeds))


@needs_morl
@pytest.mark.morl
def test_held_out_returns_equal_morl_baselines_own_evaluation_loop():
    """The same policies and episodes through morl-baselines' ``policy_evaluation_mo`` on a
    plain ``mo_gymnasium.make`` environment give the recorded held-out returns to 1e-9, and this
    tool's discounted returns, HV and EUM to 1e-6: its loop forms each discounted term
    ``gamma * r`` in float32 (a Python float times MO-Gymnasium's float32 reward), where this
    tool sums in float64; the undiscounted sums are float64 on both sides."""
    folder = DOCS / "pgmorl-paper-swimmer-study" / "runs" / "mo-swimmer-v5" / "pgmorl" / "trial_02"
    record = load_run(folder)
    info = record.config["held_out"]
    assert info["discount"] == 0.99 and record.held_out_discounted is not None
    seeds = reset_seeds(info["seed"], info["episodes"])
    theirs: dict[str, list] = {"returns": [], "discounted": []}
    for theta in record.weights:
        env = SeededResets(mo_gym.make(record.env_id), seeds)
        agent = PolicyAgent(record.policy, theta, info["discount"])
        *_, vec, disc = policy_evaluation_mo(agent, env, np.full(2, 0.5), rep=info["episodes"])
        theirs["returns"].append(vec)
        theirs["discounted"].append(disc)
        env.close()
    settings = record.evaluation_settings(info["episodes"], engine="gym")
    ours = {
        kind: evaluate(replace(settings, gamma=gamma), record.weights, info["seed"]).mean_returns
        for kind, gamma in (("returns", 1.0), ("discounted", 0.99))
    }
    np.testing.assert_allclose(np.array(theirs["returns"]), record.held_out, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours["returns"], record.held_out, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours["discounted"], record.held_out_discounted, rtol=1e-9, atol=0)
    np.testing.assert_allclose(np.array(theirs["discounted"]), ours["discounted"], rtol=1e-6)
    ref = np.array([-100.0, -100.0])
    front = non_dominated_points(record.held_out_discounted)
    their_front = list(non_dominated_points(np.array(theirs["discounted"])))
    assert absolute_hypervolume(front, ref) == pytest.approx(morl_hv(ref, their_front), rel=1e-6)
    weights = equally_spaced_weights(2, 50)
    assert expected_utility(front) == pytest.approx(
        morl_eum(their_front, weights_set=weights), rel=1e-6
    )


# -- studies ---------------------------------------------------------------------------------

STUDY = """
[study]
name = "{name}"
seed = 5
environments = ["deep-sea-treasure-v0"]
algorithms = {algorithms}
trials = 2

[run]
pop_size = 4
generations = 1
episodes = 1
max_episode_steps = 20
held_out_episodes = 2
"""


def make_study(root: Path, name: str, algorithms: list[str], *extra: str) -> Path:
    source = root / f"{name}.toml"
    source.write_text(textwrap.dedent(STUDY.format(name=name, algorithms=json.dumps(algorithms))))
    out = root / name
    assert main(["study", str(source), "--out", str(out), "--quiet", *extra]) == 0
    return out


def final_values(report: Path, indicator: str) -> dict[tuple[str, str, str], float]:
    with open(report / "final_indicators.csv") as handle:
        return {
            (r["env"], r["algorithm"], r["trial"]): float(r["value"])
            for r in csv.DictReader(handle)
            if r["indicator"] == indicator
        }


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    root = tmp_path_factory.mktemp("protocols")
    first = make_study(root, "first", ["omopso", "cmaes-ws"])
    second = make_study(root, "second", ["omopso", "nsga2"], "--reuse", str(first))
    return root, first, second


@pytest.mark.slow
def test_runs_record_discounted_held_out_returns(studies):
    _, first, _ = studies
    for folder in sorted((first / "runs").glob("*/*/trial_*")):
        record = load_run(folder)
        assert record.config["held_out"]["discount"] == 0.99
        assert (folder / DISCOUNTED_FILE).is_file()
        assert record.held_out_discounted.shape == record.held_out.shape
        # the same episodes: on the time objective (-1 a step) discounting shrinks the cost
        assert (np.abs(record.held_out_discounted[:, 1]) <= np.abs(record.held_out[:, 1])).all()


@pytest.mark.slow
def test_the_same_run_has_the_same_absolute_hv_in_two_studies(studies):
    root, first, second = studies
    assert (second / "runs" / "deep-sea-treasure-v0" / "omopso").is_dir()
    for protocol in ("paper", "morl-baselines"):
        reports = [root / f"{s.name}-{protocol}" for s in (first, second)]
        for study, report in zip((first, second), reports, strict=True):
            assert main(["report", str(study), "--out", str(report), "--protocol", protocol]) == 0
        a, b = (final_values(r, "hv_abs") for r in reports)
        shared = [k for k in a if k[1] == "omopso"]
        assert len(shared) == 2 and all(a[k] == b[k] for k in shared)
        assert any(a[k] > 0 for k in shared)


@needs_morl
@pytest.mark.slow
def test_the_morl_baselines_protocol_equals_morl_baselines(studies):
    root, first, _ = studies
    report = root / "first-morl-baselines-check"
    assert main(["report", str(first), "--out", str(report), "--protocol", "morl-baselines"]) == 0
    hv, eum = final_values(report, "hv_abs"), final_values(report, "eum")
    ref = np.array([0.0, -25.0])  # morl-baselines' deep-sea-treasure point
    for folder in sorted((first / "runs").glob("*/*/trial_*")):
        record = load_run(folder)
        key = (record.env_id, record.algorithm, str(record.trial))
        front = non_dominated_points(record.held_out_discounted)
        assert hv[key] == pytest.approx(morl_hv(ref, list(front)), rel=1e-9, abs=1e-9)
        expected = morl_eum(list(front), weights_set=equally_spaced_weights(2, 50))
        assert eum[key] == pytest.approx(expected, rel=1e-9)
    with open(report / "final_indicators.csv") as handle:
        assert {r["returns"] for r in csv.DictReader(handle)} == {"held-out gamma=0.99"}


@pytest.mark.slow
def test_the_protocol_table(studies):
    root, first, _ = studies
    report = root / "first-pgmorl"
    assert main(["report", str(first), "--out", str(report), "--protocol", "pgmorl"]) == 0
    with open(report / "protocol.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["algorithm"] for r in rows] == ["omopso", "cmaes-ws"]
    for row in rows:
        assert row["env"] == "deep-sea-treasure-v0" and row["objectives"] == "treasure;time"
        assert row["horizon"] == "20" and row["gamma"] == "1.0"
        assert (
            row["reference_point"] == "0.0 -25.0"
            and "morl-baselines" in row["reference_point_source"]
        )
        assert row["episodes"] == "1" and row["held_out_episodes"] == "2"
        assert float(row["evaluations"]) == 8.0 and float(row["steps"]) > 0
    page = (report / "index.html").read_text()
    assert "<h2>Protocol</h2>" in page and "protocol.csv" in page
    summary = json.loads((report / "summary.json").read_text())
    assert summary["protocol"]["name"] == "pgmorl"
    assert "hv_abs" in summary["utility"]["indicators"]
    assert "HV at r" in (report / "table_utility.md").read_text()


@pytest.mark.slow
def test_a_ref_point_overrides_the_declared_one(studies, capsys):
    root, first, _ = studies
    report, plain = root / "first-override", root / "first-declared"
    assert main(["report", str(first), "--out", str(plain)]) == 0
    code, _, err = cli(
        capsys, "report", first, "--out", report, "--ref-point", "deep-sea-treasure-v0=-1,-30"
    )
    assert code == 0, err
    declared = final_values(plain, "hv_abs")
    moved = final_values(report, "hv_abs")
    assert all(moved[k] >= declared[k] for k in declared) and moved != declared
    code, _, err = cli(
        capsys, "report", first, "--out", root / "x", "--ref-point", "deep-sea-treasure-v0=1,2,3"
    )
    assert code == 2
    one_line(err, "3 values", "2 objectives")


@pytest.mark.slow
def test_held_out_adds_discounted_returns_to_an_older_run_folder(studies, tmp_path, capsys):
    _, first, _ = studies
    source = next(iter(sorted((first / "runs").glob("*/*/trial_*"))))
    folder = tmp_path / "old"
    shutil.copytree(source, folder)
    expected = load_run(folder).held_out_discounted
    held_out = (folder / HELD_OUT_FILE).read_bytes()
    # the folder as it was before discounted returns existed
    config = json.loads((folder / "config.json").read_text())
    del config["held_out"]["discount"]
    (folder / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    (folder / DISCOUNTED_FILE).unlink()
    assert load_run(folder).held_out_discounted is None
    code, out, err = cli(capsys, "held-out", folder, "--held-out-episodes", "2", "--quiet")
    assert code == 0, err
    assert "1 run(s) added" in out
    record = load_run(folder)
    np.testing.assert_array_equal(record.held_out_discounted, expected)  # the same episodes
    assert (folder / HELD_OUT_FILE).read_bytes() == held_out
    assert record.config["held_out"]["discount"] == 0.99
    code, out, _ = cli(capsys, "held-out", folder, "--held-out-episodes", "2", "--quiet")
    assert code == 0 and "1 already had them" in out
    # another γ is refused without --force, and replaces the discounted returns with it
    code, _, err = cli(capsys, "held-out", folder, "--held-out-episodes", "2", "--gamma", "0.9")
    assert code == 1 and "gamma 0.99, not 0.9; pass --force" in err
    code, _, err = cli(
        capsys, "held-out", folder, "--held-out-episodes", "2", "--gamma", "1", "--force"
    )
    assert code == 0, err
    record = load_run(folder)
    np.testing.assert_array_equal(record.held_out_discounted, record.held_out)  # γ = 1


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize("gamma", ["0", "-0.5", "1.5", "nan"])
def test_a_discount_outside_the_unit_interval_is_one_line(capsys, tmp_path, gamma):
    code, _, err = cli(capsys, "held-out", tmp_path, "--gamma", gamma)
    assert code == 2
    one_line(err, "(0, 1]")


def test_an_unknown_protocol_or_environment_is_one_line(capsys, tmp_path):
    code, _, err = cli(capsys, "report", tmp_path, "--protocol", "cmorl")
    assert code == 2
    one_line(err, "--protocol", "cmorl")
    code, _, err = cli(capsys, "report", tmp_path, "--ref-point", "mo-swimer-v5=1,2")
    assert code == 2
    one_line(err, "unknown environment", "mo-swimer-v5")
    code, _, err = cli(capsys, "report", tmp_path, "--ref-point", "mo-swimmer-v5=1,inf")
    assert code == 2
    one_line(err, "not finite")


def older_copy(study: Path, folder: Path) -> Path:
    """A copy of ``study`` as held-out evaluation left it before discounted returns existed."""
    shutil.copytree(study, folder, symlinks=True)
    for config in folder.glob("runs/*/*/trial_*/config.json"):
        (config.parent / DISCOUNTED_FILE).unlink(missing_ok=True)
        data = json.loads(config.read_text())
        data["held_out"].pop("discount", None)
        config.write_text(json.dumps(data, indent=2))
    return folder


def test_a_discounted_protocol_on_folders_without_discounted_returns_is_one_line(capsys, tmp_path):
    study = older_copy(DOCS / "pgmorl-paper-swimmer-study", tmp_path / "older")
    code, _, err = cli(
        capsys, "report", study, "--out", tmp_path / "r", "--protocol", "morl-baselines"
    )
    assert code == 2
    one_line(err, "held_out_discounted.csv", "omopso-rl held-out", "--gamma 0.99")
    code, _, err = cli(
        capsys,
        "report",
        study,
        "--out",
        tmp_path / "r",
        "--protocol",
        "morl-baselines",
        "--returns",
        "training",
    )
    assert code == 2
    one_line(err, "training returns are undiscounted")
