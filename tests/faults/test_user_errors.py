"""Every mistake is one line and exit 2, a researcher's own algorithm included; nothing dropped
or replaced silently (each numbered case of the reading that found them, and its variants)."""

from __future__ import annotations

import json
import os
import shutil
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from cli_checks import cli, one_line
from serial_executor import SerialExecutor

from omopso_rl.core.errors import UserError
from omopso_rl.run.folder import RunRecord, load_run, write_run
from omopso_rl.run.runner import RunSpec
from omopso_rl.run.runner import run as run_spec

TINY = ["--pop-size", "4", "--generations", "2", "--quiet"]

# A researcher's module of algorithms, each failing in its own way.
USER_MODULE = """
from pymoo.core.population import Population

from omopso_rl.algorithms.baselines import make_nsga2


def raises_runtime(pop_size, n_obj):
    raise RuntimeError("the factory's own message")


def raises_key(pop_size, n_obj):
    raise KeyError("missing_key")


def raises_multiline(pop_size, n_obj):
    raise ValueError("first line\\nsecond line")


def _failing_at(generation, error):
    def make(pop_size, n_obj):
        algorithm = make_nsga2(pop_size, n_obj)
        advance = algorithm._advance
        seen = {"n": 0}

        def failing(*args, **kwargs):
            seen["n"] += 1
            if seen["n"] >= generation:
                raise error
            return advance(*args, **kwargs)

        algorithm._advance = failing
        return algorithm

    return make


fails_in_generation_1 = _failing_at(1, ValueError("a generation's own message"))
fails_in_generation_2 = _failing_at(2, ZeroDivisionError("division by zero in step"))


def fails_in_setup(pop_size, n_obj):
    algorithm = make_nsga2(pop_size, n_obj)

    def setup(*args, **kwargs):
        raise AttributeError("no attribute 'sampler'")

    algorithm.setup = setup
    return algorithm


def empty_result(pop_size, n_obj):
    algorithm = make_nsga2(pop_size, n_obj)

    def no_optimum(*args, **kwargs):
        algorithm.opt = Population.empty()

    algorithm._set_optimum = no_optimum
    return algorithm


def no_result(pop_size, n_obj):
    algorithm = make_nsga2(pop_size, n_obj)

    def no_optimum(*args, **kwargs):
        algorithm.opt = None

    algorithm._set_optimum = no_optimum
    return algorithm


def works(pop_size, n_obj):
    return make_nsga2(pop_size, n_obj)
"""


@pytest.fixture(scope="module")
def user_module(tmp_path_factory):
    """The importable package ``userlab`` (``userlab.algos`` and modules that fail to import)."""
    root = tmp_path_factory.mktemp("user-code")
    package = root / "userlab"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "algos.py").write_text(USER_MODULE)
    (package / "needs_missing.py").write_text("import not_installed_dependency_xyz\n")
    (package / "bad_name.py").write_text("from os import no_such_name_xyz\n")
    (package / "raises.py").write_text("raise RuntimeError('at import')\n")
    sys.path.insert(0, str(root))
    yield "userlab"
    sys.path.remove(str(root))
    for name in [m for m in sys.modules if m == "userlab" or m.startswith("userlab.")]:
        del sys.modules[name]


def _study_file(folder: Path, algorithms, environments=("zdt1",), trials=1, extra="") -> Path:
    path = folder / "study.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            [study]
            name = "user-errors"
            seed = 3
            environments = {json.dumps(list(environments))}
            algorithms = {json.dumps(list(algorithms))}
            trials = {trials}

            [run]
            pop_size = 4
            generations = 1
            """
        )
        + textwrap.dedent(extra)
    )
    return path


# --------------------------------------------------------------------------------------------
# (1) a researcher's algorithm that fails


@pytest.mark.parametrize(
    "factory, fragments",
    [
        ("raises_runtime", ["its factory failed", "RuntimeError: the factory's own message"]),
        ("raises_key", ["its factory failed", "KeyError: 'missing_key'"]),
        ("raises_multiline", ["its factory failed", "ValueError: first line"]),
    ],
)
@pytest.mark.parametrize("command", ["run", "study"])
def test_a_failing_factory_is_one_line(user_module, tmp_path, capsys, factory, fragments, command):
    name = f"{user_module}.algos:{factory}"
    out = tmp_path / "out"
    if command == "run":
        code, _, err = cli(capsys, "run", "--env", "zdt1", "--algorithm", name, *TINY, "--out", out)
    else:
        study = _study_file(tmp_path, [name])
        code, _, err = cli(capsys, "study", study, "--out", out, "--quiet")
    assert code == 2
    line = one_line(err, repr(name), *fragments)
    assert "second line" not in line
    assert not out.exists()


@pytest.mark.parametrize(
    "factory, fragments",
    [
        ("fails_in_generation_1", ["failed in generation 1", "ValueError: a generation's own"]),
        ("fails_in_generation_2", ["failed in generation 2", "ZeroDivisionError: division"]),
        ("fails_in_setup", ["failed in its setup", "AttributeError: no attribute 'sampler'"]),
        ("empty_result", ["empty result in generation 0"]),
        ("no_result", ["empty result in generation 0"]),
    ],
)
def test_an_algorithm_that_fails_during_a_run_is_one_line(
    user_module, tmp_path, capsys, factory, fragments
):
    name = f"{user_module}.algos:{factory}"
    out = tmp_path / "run"
    code, _, err = cli(capsys, "run", "--env", "zdt1", "--algorithm", name, *TINY, "--out", out)
    assert code == 2
    one_line(err, repr(name), *fragments)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_an_algorithm_that_fails_on_an_environment_is_one_line(user_module, tmp_path, capsys):
    name = f"{user_module}.algos:fails_in_generation_2"
    out = tmp_path / "run"
    args = ["--env", "stub-continuous-v0", "--episodes", "1", "--workers", "1"]
    code, _, err = cli(capsys, "run", *args, "--algorithm", name, *TINY, "--out", out)
    assert code == 2
    one_line(err, repr(name), "failed in generation 2", "ZeroDivisionError")


def test_a_studys_failing_algorithm_is_its_failure_and_the_others_are_kept(
    user_module, tmp_path, capsys
):
    from omopso_rl.study import load_study, run_study

    failing = f"{user_module}.algos:empty_result"
    study = load_study(_study_file(tmp_path, ["nsga2", failing]))
    out = tmp_path / "study"
    result = run_study(study, out, quiet=True, executor=SerialExecutor())
    assert len(result.completed) == 1 and len(result.failures) == 1
    (job, failure) = result.failures[0]
    assert "empty result in generation 0" in failure.error and "\n" not in failure.error
    assert load_run(out / "runs" / "zdt1" / "nsga2" / "trial_00").algorithm == "nsga2"
    failures = json.loads((out / "failures.json").read_text())
    assert "empty result" in json.dumps(failures)


def test_the_packages_own_algorithms_keep_their_traceback(monkeypatch):
    """A bug of a registered algorithm is no user mistake: it is not turned into one line."""
    from pymoo.algorithms.moo.nsga2 import NSGA2

    def broken(self, *args, **kwargs):
        raise ZeroDivisionError("a bug of ours")

    monkeypatch.setattr(NSGA2, "_advance", broken)
    with pytest.raises(ZeroDivisionError):
        run_spec(RunSpec("zdt1", "nsga2", pop_size=4, generations=2))


# --------------------------------------------------------------------------------------------
# (2) a module that fails to import: which module is missing


@pytest.mark.parametrize(
    "module, fragments, absent",
    [
        ("needs_missing", ["fails to import", "'not_installed_dependency_xyz'"], "no module"),
        ("bad_name", ["fails to import", "ImportError", "no_such_name_xyz"], "no module"),
        ("raises", ["fails to import", "RuntimeError: at import"], "no module"),
        ("no_such_module", ["no module 'userlab.no_such_module'"], "fails to import"),
    ],
)
@pytest.mark.parametrize("command", ["run", "study"])
def test_an_import_failure_names_the_module_that_is_missing(
    user_module, tmp_path, capsys, module, fragments, absent, command
):
    name = f"{user_module}.{module}:make"
    out = tmp_path / "out"
    if command == "run":
        code, _, err = cli(capsys, "run", "--env", "zdt1", "--algorithm", name, *TINY, "--out", out)
    else:
        code, _, err = cli(capsys, "study", _study_file(tmp_path, [name]), "--out", out, "--quiet")
    assert code == 2
    line = one_line(err, *fragments)
    assert absent not in line
    assert not out.exists()


def test_a_missing_package_is_named_itself(tmp_path, capsys):
    code, _, err = cli(
        capsys,
        "run",
        "--env",
        "zdt1",
        "--algorithm",
        "nopackage_xyz.mod:make",
        *TINY,
        "--out",
        tmp_path / "o",
    )
    assert code == 2
    one_line(err, "no module 'nopackage_xyz'")


# --------------------------------------------------------------------------------------------
# Run folders to damage


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A run on the stub environment (held-out returns included) and one on a test problem."""
    root = tmp_path_factory.mktemp("runs")
    env = run_spec(
        RunSpec(
            "stub-continuous-v0",
            "nsga2",
            pop_size=4,
            generations=1,
            episodes=1,
            held_out_episodes=2,
            workers=1,
        )
    )
    write_run(root / "env", env)
    write_run(root / "zdt1", run_spec(RunSpec("zdt1", "nsga2", pop_size=4, generations=1)))
    return root


def _copy(folder: Path, target: Path) -> Path:
    shutil.copytree(folder, target)
    return target


# --------------------------------------------------------------------------------------------
# (4) a policies.npz that is no archive: never numpy's advice to unpickle it


def _text(path: Path) -> None:
    path.write_text("weights = [1, 2, 3]\n")


def _npy(path: Path) -> None:
    with open(path, "wb") as handle:
        np.save(handle, np.zeros((2, 2)))


def _pickled_npy(path: Path) -> None:
    with open(path, "wb") as handle:
        np.save(handle, np.array([{"a": 1}], dtype=object), allow_pickle=True)


def _link_to_text(path: Path) -> None:
    target = path.parent.parent / f"{path.parent.name}-system-file"
    target.write_text("root:x:0:0:root:/root:/bin/bash\n")
    path.unlink()
    path.symlink_to(target)


def _empty(path: Path) -> None:
    path.write_bytes(b"")


@pytest.mark.parametrize("damage", [_text, _npy, _pickled_npy, _link_to_text, _empty])
def test_a_policies_file_that_is_no_archive_is_said_so(folders, tmp_path, capsys, damage):
    folder = _copy(folders / "env", tmp_path / "run")
    damage(folder / "policies.npz")
    with pytest.raises(UserError) as error:
        load_run(folder)
    message = str(error.value)
    assert "policies.npz" in message and "not an .npz archive" in message, message
    assert "pickle" not in message.lower()
    for argv in (
        ["evaluate", folder, "--episodes", "1", "--workers", "1"],
        ["render", folder, "--out", tmp_path / "videos", "--quiet"],
    ):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        line = one_line(err, "policies.npz", "not an .npz archive")
        assert "pickle" not in line.lower()
    code, out, err = cli(
        capsys, "held-out", folder, "--held-out-episodes", "3", "--force", "--quiet"
    )
    assert code == 1 and "not an .npz archive" in err and "pickle" not in err.lower()
    assert "Traceback" not in err


def test_a_zip_without_the_arrays_names_the_file(folders, tmp_path):
    import zipfile

    folder = _copy(folders / "env", tmp_path / "run")
    with zipfile.ZipFile(folder / "policies.npz", "w") as archive:
        archive.writestr("notes.txt", "not an array")
    with pytest.raises(UserError, match=r"corrupt run folder: policies\.npz"):
        load_run(folder)


# --------------------------------------------------------------------------------------------
# (6) an identity file of an unknown format


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """A finished study of two algorithms on a test problem, two trials each."""
    from omopso_rl.study import load_study, run_study

    root = tmp_path_factory.mktemp("study")
    source = _study_file(root, ["spea2", "nsga2"], trials=2)
    run_study(load_study(source), root / "study", quiet=True, executor=SerialExecutor())
    return root / "study", source


def _with_format(study: Path, target: Path, value) -> Path:
    copy = _copy(study, target)
    stored = json.loads((copy / "study.json").read_text())
    stored["format"] = value
    (copy / "study.json").write_text(json.dumps(stored))
    return copy


@pytest.mark.parametrize("value", [99, 0, "1", None, 1.0])
def test_a_study_of_an_unknown_format_is_refused(small_study, tmp_path, capsys, value):
    study, source = small_study
    copy = _with_format(study, tmp_path / "copy", value)
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    code, _, err = cli(capsys, "study", source, "--out", copy, "--quiet")
    assert code == 2
    one_line(err, "study.json", "format", repr(value))
    code, _, err = cli(capsys, "report", copy, "--out", tmp_path / "r", "--returns", "training")
    assert code == 2
    one_line(err, "study.json", "format")
    assert not (tmp_path / "r").exists()
    code, _, err = cli(capsys, "held-out", copy, "--held-out-episodes", "2", "--quiet")
    assert code == 2
    one_line(err, "study.json", "format")
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before


def test_a_study_file_without_format_is_the_first_format(small_study, tmp_path, capsys):
    study, source = small_study
    copy = _copy(study, tmp_path / "copy")
    stored = json.loads((copy / "study.json").read_text())
    del stored["format"]
    (copy / "study.json").write_text(json.dumps(stored))
    code, out, err = cli(capsys, "study", source, "--out", copy, "--quiet")
    assert code == 0, err
    assert "complete" in out


def test_a_sensitivity_folder_of_an_unknown_format_is_refused(tmp_path, capsys):
    from omopso_rl.jobs.service import stored_identity

    folder = tmp_path / "sens"
    folder.mkdir()
    (folder / "sensitivity.json").write_text(json.dumps({"format": 7, "identity": {}}))
    with pytest.raises(UserError, match="format 7"):
        stored_identity(folder, "sensitivity.json")


# --------------------------------------------------------------------------------------------
# (7) held-out takes locks and re-checks --force before it writes


def test_held_out_on_a_run_folder_in_use_is_refused(folders, tmp_path, capsys):
    from omopso_rl.jobs.locks import DirectoryLock

    folder = _copy(folders / "env", tmp_path / "run")
    before = (folder / "held_out.csv").read_bytes()
    with DirectoryLock(folder, "held-out evaluation"):
        code, out, err = cli(
            capsys, "held-out", folder, "--held-out-episodes", "3", "--force", "--quiet"
        )
    assert code == 1
    assert "is in use by another omopso-rl process" in err and "Traceback" not in err
    assert "0 run(s) added" in out
    assert (folder / "held_out.csv").read_bytes() == before
    code, out, err = cli(
        capsys, "held-out", folder, "--held-out-episodes", "3", "--force", "--quiet"
    )
    assert code == 0, err
    assert load_run(folder).config["held_out"]["episodes"] == 3


@pytest.mark.parametrize("inside", ["runs/zdt1/nsga2/trial_00", "runs/zdt1", "runs"])
def test_held_out_inside_a_study_another_process_holds_is_refused(
    small_study, tmp_path, capsys, inside
):
    from omopso_rl.jobs.locks import FolderLock

    study, _ = small_study
    copy = _copy(study, tmp_path / "copy")
    with FolderLock(copy, kind="study"):
        code, _, err = cli(capsys, "held-out", copy / inside, "--held-out-episodes", "2", "--quiet")
    assert code == 2
    one_line(err, str(copy), "is in use by another omopso-rl process")


def test_held_out_rechecks_force_before_writing(folders, tmp_path, monkeypatch):
    """Returns that another writer put in place while these were evaluated are never replaced."""
    from omopso_rl.run import held_out as heldout
    from omopso_rl.run.folder import update_held_out

    folder = _copy(folders / "env", tmp_path / "run")
    real = heldout.evaluate_held_out

    def meanwhile(*args, **kwargs):
        result = real(*args, **kwargs)
        record = load_run(folder)  # another process writes returns over 7 episodes
        update_held_out(
            folder, record, record.held_out, {**record.config["held_out"], "episodes": 7}
        )
        return result

    monkeypatch.setattr(heldout, "evaluate_held_out", meanwhile)
    with pytest.raises(UserError, match="changed while these were evaluated"):
        heldout.add_held_out(folder, episodes=3, force=True)
    assert load_run(folder).config["held_out"]["episodes"] == 7


def test_held_out_on_test_problem_runs_says_they_do_not_apply(folders, tmp_path, capsys):
    folder = _copy(folders / "zdt1", tmp_path / "run")
    code, out, err = cli(capsys, "held-out", folder, "--held-out-episodes", "3", "--quiet")
    assert code == 0, err
    assert "0 already had them" in out and "1 on test problems" in out
    assert "do not apply" in out


# --------------------------------------------------------------------------------------------
# (8) the reference of the arrows


def _table(tmp_path: Path, algorithms) -> Path:
    rows = ["env,algorithm,trial,indicator,value"]
    for a, algorithm in enumerate(algorithms):
        for trial in range(3):
            rows.append(f"e,{algorithm},{trial},hv,{a + 0.1 * trial}")
    path = tmp_path / "table.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def test_stats_refuses_a_reference_outside_the_table(tmp_path, capsys):
    table = _table(tmp_path, ["nsga2", "moead"])
    code, out, err = cli(capsys, "stats", table, "--reference", "spea2")
    assert code == 2
    one_line(err, "'spea2'", "nsga2, moead")
    code, out, err = cli(capsys, "stats", table, "--reference", "nope")
    assert code == 2 and out == ""


def test_stats_without_the_default_reference_names_the_one_it_picks(tmp_path, capsys):
    table = _table(tmp_path, ["moead", "nsga2"])
    code, out, err = cli(capsys, "stats", table)
    assert code == 0
    # the first algorithm in the table's order (the registry's for registered names)
    one_line(err, "warning", "omopso", "the reference is nsga2")
    assert json.loads(out)["reference_algorithm"] == "nsga2"


def test_a_factory_can_be_the_reference(tmp_path, capsys):
    factory = "userlab.algos:works"
    table = _table(tmp_path, ["nsga2", factory])
    code, out, err = cli(capsys, "stats", table, "--reference", factory)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["reference_algorithm"] == factory
    assert summary["hv"]["cells"]["e"]["nsga2"]["vs_reference"] is not None


def test_report_refuses_a_reference_outside_the_study(small_study, tmp_path, capsys):
    study, _ = small_study
    out = tmp_path / "report"
    code, _, err = cli(capsys, "report", study, "--out", out, "--reference", "omopso")
    assert code == 2
    one_line(err, "'omopso'", "spea2, nsga2")
    assert not out.exists()


def test_report_without_the_default_reference_names_the_one_it_picks(small_study, tmp_path, capsys):
    study, _ = small_study
    out = tmp_path / "report"
    code, _, err = cli(capsys, "report", study, "--out", out)
    assert code == 0, err
    assert "the reference is spea2, the first algorithm" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference_algorithm"] == "spea2"
    assert "reference_note" in summary
    # (smaller point) the study's own order, not the registry's (nsga2 comes first there)
    assert summary["algorithms"] == ["spea2", "nsga2"]
    page = (out / "index.html").read_text()
    assert page.index("SPEA2") < page.index("NSGA-II")
    code, _, err = cli(capsys, "report", study, "--out", tmp_path / "r2", "--reference", "nsga2")
    assert code == 0, err
    assert json.loads((tmp_path / "r2" / "summary.json").read_text())["reference_algorithm"] == (
        "nsga2"
    )


def test_summaries_keep_a_given_order():
    from omopso_rl.analysis.summary import Observation, summarise

    observations = [
        Observation("e", algorithm, str(trial), "hv", float(trial + len(algorithm)))
        for algorithm in ("nsga2", "moead", "x.y:z")
        for trial in range(3)
    ]
    summary = summarise(observations, order=["x.y:z", "moead"])
    assert summary["algorithms"] == ["x.y:z", "moead", "nsga2"]
    assert summary["reference_algorithm"] == "x.y:z"


# --------------------------------------------------------------------------------------------
# (9) an output name too long for the temporary names beside it


def _name_limit(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--env", "zdt1", *TINY, "--out", "{out}"],
        ["study", "{study}", "--out", "{out}", "--quiet"],
        ["report", "{results}", "--out", "{out}", "--returns", "training"],
        ["evaluate", "{run}", "--episodes", "1", "--out", "{out}"],
        ["stats", "{table}", "--out", "{out}"],
    ],
)
def test_a_name_too_long_is_refused_before_any_work(
    small_study, folders, tmp_path, capsys, monkeypatch, argv
):
    from omopso_rl.run import runner
    from omopso_rl.run.outputs import NAME_OVERHEAD

    def no_work(*args, **kwargs):
        raise AssertionError("the search ran")

    monkeypatch.setattr(runner, "search", no_work)
    limit = _name_limit(tmp_path)
    out = tmp_path / ("n" * (limit - NAME_OVERHEAD + 1))
    study, source = small_study
    values = {
        "out": out,
        "study": source,
        "results": study,
        "run": folders / "env",
        "table": _table(tmp_path, ["nsga2", "moead"]),
    }
    code, _, err = cli(capsys, *[str(a).format(**values) for a in argv])
    assert code == 2
    one_line(err, "bytes long", f"at most {limit - NAME_OVERHEAD}")
    assert not out.exists()


def test_the_longest_name_that_fits_is_written(tmp_path, capsys):
    from omopso_rl.run.outputs import NAME_OVERHEAD

    out = tmp_path / ("n" * (_name_limit(tmp_path) - NAME_OVERHEAD))
    code, _, err = cli(capsys, "run", "--env", "zdt1", *TINY, "--out", out)
    assert code == 0, err
    assert load_run(out).env_id == "zdt1"


# --------------------------------------------------------------------------------------------
# (10) --executor ray without Ray: refused before anything is written


@pytest.fixture
def without_ray(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # ``import ray`` raises ImportError


@pytest.mark.parametrize("given", ["option", "file"])
def test_ray_without_ray_is_refused_before_the_study_is_written(
    without_ray, tmp_path, capsys, given
):
    extra = '\n[execution]\nexecutor = "ray"\n' if given == "file" else ""
    study = _study_file(tmp_path, ["nsga2"], extra=extra)
    options = ["--executor", "ray"] if given == "option" else []
    out = tmp_path / "study"
    code, _, err = cli(capsys, "study", study, "--out", out, "--quiet", *options)
    assert code == 2
    one_line(err, "needs Ray")
    assert not out.exists()
    # nothing left behind that blocks another study from the folder
    out.mkdir()
    code, _, err = cli(capsys, "study", study, "--out", out, "--quiet", *options)
    assert code == 2 and list(out.iterdir()) == []


def test_ray_without_ray_is_refused_before_the_analysis_is_written(without_ray, tmp_path, capsys):
    source = tmp_path / "sens.toml"
    source.write_text(SENSITIVITY)
    out = tmp_path / "sens"
    code, _, err = cli(capsys, "sensitivity", source, "--out", out, "--quiet", "--executor", "ray")
    assert code == 2
    one_line(err, "needs Ray")
    assert not out.exists()


SENSITIVITY = """
[sensitivity]
seed = 1
algorithms = ["omopso"]
environments = ["zdt1"]
method = "morris"
trajectories = 2
levels = 4
replicates = 1

[run]
evaluations = 40
pop_size = 4

[parameters]
c1 = [0.5, 2.5]
"""


# --------------------------------------------------------------------------------------------
# (11) a front whose objectives are not its environment's


def _with_objectives(folders: Path, target: Path, m: int) -> Path:
    record = load_run(folders / "env")
    names = [f"objective_{i}" for i in range(m)]

    def columns(a: np.ndarray) -> np.ndarray:
        return np.resize(a, (len(a), m)) if len(a) else np.empty((0, m))

    config = {**record.config, "objective_names": names}
    changed = RunRecord(
        config=config,
        objective_names=names,
        front=columns(record.front),
        weights=record.weights,
        policy=record.policy,
        history=record.history,
        history_fronts={g: columns(f) for g, f in record.history_fronts.items()},
        held_out=columns(record.held_out),
    )
    return write_run(target, changed)


@pytest.mark.parametrize("m", [3, 4])
def test_a_front_with_other_objectives_than_its_environment_is_one_line(
    folders, tmp_path, capsys, m
):
    folder = _with_objectives(folders, tmp_path / "run", m)
    code, _, err = cli(capsys, "evaluate", folder, "--episodes", "1", "--workers", "1")
    assert code == 2
    one_line(err, str(folder), f"{m} objectives", "stub-continuous-v0 has 2")
    code, _, err = cli(capsys, "render", folder, "--out", tmp_path / "videos", "--quiet")
    assert code == 2
    one_line(err, str(folder), f"{m} objectives", "stub-continuous-v0 has 2")
    before = (folder / "held_out.csv").read_bytes()
    code, out, err = cli(
        capsys, "held-out", folder, "--held-out-episodes", "3", "--force", "--quiet"
    )
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("omopso-rl: error:")]
    assert len(errors) == 1 and f"{m} objectives" in errors[0]
    assert (folder / "held_out.csv").read_bytes() == before


# --------------------------------------------------------------------------------------------
# Smaller points


def test_a_budget_below_the_population_is_blamed_as_such(tmp_path):
    from omopso_rl.sensitivity import load

    source = tmp_path / "sens.toml"
    source.write_text(SENSITIVITY.replace("evaluations = 40\npop_size = 4\n", "evaluations = 5\n"))
    with pytest.raises(UserError) as error:
        load(source)
    message = str(error.value)
    assert "budget" in message and "5 evaluations" in message and "population" in message
    assert "c1" not in message and "low end" not in message
    # a population that the analysed parameter sets is still blamed on its range
    varied = SENSITIVITY.replace("evaluations = 40\npop_size = 4\n", "evaluations = 8\n")
    source.write_text(varied.replace("c1 = [0.5, 2.5]", "pop_size = [4, 10]"))
    with pytest.raises(UserError, match="pop_size"):
        load(source)


@pytest.mark.parametrize(
    "option, value, key",
    [("--envs", "zdt9", "--envs"), ("--algorithms", "nsga", "--algorithms")],
)
def test_a_typo_on_the_command_line_is_not_blamed_on_the_study_file(
    tmp_path, capsys, option, value, key
):
    study = _study_file(tmp_path, ["nsga2"])
    code, _, err = cli(capsys, "study", study, "--out", tmp_path / "o", "--quiet", option, value)
    assert code == 2
    line = one_line(err, f"{key}: unknown")
    assert str(study) not in line
    # the same mistake in the file names the file
    bad = _study_file(
        tmp_path,
        ["nsga"] if key == "--algorithms" else ["nsga2"],
        environments=["zdt9"] if key == "--envs" else ["zdt1"],
    )
    code, _, err = cli(capsys, "study", bad, "--out", tmp_path / "o", "--quiet")
    assert code == 2
    one_line(err, f"{bad}: unknown")


def test_a_resume_names_only_what_stops_it(tmp_path):
    from omopso_rl.jobs.service import amend_identity, open_folder

    out = tmp_path / "study"
    identity = {"name": "s", "trials": 2, "held_out_episodes": 10}
    grows = frozenset({"trials"})
    open_folder(out, identity, "study.json")
    amend_identity(out, "study.json", {"held_out_episodes": 3}, "held-out")
    with pytest.raises(UserError) as error:
        open_folder(out, {**identity, "trials": 4}, "study.json", growable=grows)
    message = str(error.value)
    assert "held_out_episodes: 10 here, 3 there" in message
    assert "set by omopso-rl held-out" in message
    assert "trials" not in message  # more trials are allowed
    assert "the settings it was started with" not in message
    open_folder(
        out, {**identity, "held_out_episodes": 3, "trials": 4}, "study.json", growable=grows
    )
    assert json.loads((out / "study.json").read_text())["identity"]["trials"] == 4


@pytest.mark.parametrize(
    "typed, first",
    [
        ("mo-swimer-v5", "mo-swimmer-v5"),
        ("ZDT1", "zdt1"),
        ("mo-hopper-v9", "mo-hopper-v5"),
        ("mo-halfcheetah", "mo-halfcheetah-v5"),
    ],
)
def test_mistyped_environment_ids_get_the_closest_first(tmp_path, capsys, typed, first):
    code, _, err = cli(capsys, "run", "--env", typed, *TINY, "--out", tmp_path / "o")
    assert code == 2
    line = one_line(err, f"unknown environment id {typed!r}", "did you mean")
    assert line.split("did you mean: ")[1].split(",")[0].rstrip("?)") == first


def test_options_of_an_algorithm_outside_the_study_are_warned(tmp_path, capsys):
    from omopso_rl.study import load_study

    extra = "\n[algorithm_options.spea2]\neliminate_duplicates = false\n"
    study = load_study(_study_file(tmp_path, ["nsga2"], extra=extra))
    err = capsys.readouterr().err
    one_line(err, "warning", "algorithm_options", "spea2", "ignored")
    assert study.algorithm_options == {"nsga2": {}}
    load_study(_study_file(tmp_path, ["nsga2", "spea2"], extra=extra))
    assert capsys.readouterr().err == ""


def test_agemoea2_compiles_with_a_cache(monkeypatch, tmp_path):
    from omopso_rl.algorithms import baselines

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "given"))
    assert baselines.numba_cache_dir() == tmp_path / "given"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert baselines.numba_cache_dir() == tmp_path / "xdg" / "omopso-rl" / "numba"
    baselines.make_agemoea2(4, 2)
    from pymoo.algorithms.moo import age, age2

    functions = [
        getattr({"age": age, "age2": age2}[m.rsplit(".", 1)[1]], n)
        for m, n in baselines.JIT_FUNCTIONS
    ]
    functions.append(age2.AGEMOEA2Survival.pairwise_distances)
    for function in functions:  # caching, unless compiled in this process before
        assert function.overloads or type(function._cache).__name__ == "FunctionCache"


@pytest.mark.slow
def test_agemoea2_is_compiled_once_per_machine(tmp_path):
    """A second process loads AGE-MOEA-II's compiled functions from the cache."""
    import subprocess

    script = textwrap.dedent(
        """
        import json
        from pymoo.algorithms.moo import age, age2
        from omopso_rl.run.runner import RunSpec, run
        run(RunSpec("zdt1", "agemoea2", pop_size=6, generations=2))
        functions = [age.find_corner_solutions, age2.AGEMOEA2Survival.pairwise_distances]
        print(json.dumps([sum(f.stats.cache_hits.values()) for f in functions]))
        """
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    hits = []
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        hits.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert hits[0] == [0, 0] and all(h > 0 for h in hits[1])
    assert list((tmp_path / "cache").rglob("*.nbi"))


def test_unbounded_action_components_get_a_head_that_acts():
    from omopso_rl.core.policies import PolicySpec, sigmoid

    inf = np.inf
    spec = PolicySpec(
        1, "continuous", 4, (2,), "tanh", (0.0, -inf, -inf, -1.0), (inf, 1.0, inf, 3.0)
    )
    z = np.array([[-30.0, -1.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0], [30.0, 1.0, -5.0, -2.0]])
    actions = spec.actions(z)
    assert np.all(np.isfinite(actions))
    assert np.all(actions[:, 0] > 0.0) and np.all(actions[:, 1] < 1.0)
    np.testing.assert_allclose(actions[:, 2], z[:, 2])  # no bounds: the output itself
    np.testing.assert_allclose(actions[:, 3], -1.0 + 4.0 * sigmoid(z[:, 3]))  # as before
    assert actions[2, 0] > actions[1, 0] > actions[0, 0]  # it moves with the network
    np.testing.assert_allclose(actions[1, 0], np.log(2.0))
    bounded = PolicySpec(1, "continuous", 1, (2,), "tanh", (-2.0,), (4.0,))
    np.testing.assert_allclose(bounded.actions(z[:, :1]), -2.0 + 6.0 * sigmoid(z[:, :1]))


def test_water_reservoir_runs_without_diverging(tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = cli(
        capsys, "run", "--env", "water-reservoir-v0", *TINY, "--episodes", "1", "--out", out
    )
    assert code == 0, err
    record = load_run(out)
    assert record.history["diverged"][-1] == 0 and record.history["episodes"][-1] > 0
    assert np.all(np.isfinite(record.front))
    assert "warnings" not in record.config or not record.config["warnings"]
