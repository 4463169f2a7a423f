"""A study: every (environment, algorithm, trial) job of a TOML file, resumable and safe.

The study folder ``<out>`` (kept by :mod:`omopso_rl.jobs.service`) holds

- ``study.json``: the resolved settings that decide the results (its identity); a folder started
  with other settings is refused, never mixed. Execution settings (workers, executor, address)
  are not part of it: they do not change any result;
- ``runs/<env_id>/<algorithm>/trial_<k>/``: one run folder per finished job (docs/run-folder.md);
- ``budgets.csv``: evaluations, episodes and environment steps of every finished run;
- ``failures.json``: the jobs that failed in the last invocation, with their errors.

Job ``(env_id, algorithm, trial)`` runs with seed ``derive_seed(study_seed, env_id, algorithm,
trial)``, so its result does not depend on which other jobs run, in what order, or where. In a
paired study (``paired = true``) every job of a trial also gets the trial seed of
:mod:`omopso_rl.run.paired_trials`: the algorithms of one trial start from the same policies and meet
the same episodes.
Starting the same study again runs only the jobs without a run folder.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from .algorithms.registry import ALGORITHMS, check_algorithm, folder_name
from .core.envs import check_env_id
from .core.errors import UserError
from .core.machine import available_memory, format_bytes
from .core.memory import spec_memory
from .core.run_settings import RUN_SETTINGS, RunSettings, checked, recorded
from .core.seeding import derive_seed
from .core.testproblems import is_test_problem
from .core.tomlfile import check_names, check_table, load_toml, read_text
from .evaluation import DEFAULT_ENGINE, ENGINES
from .jobs import service as jobs
from .jobs.budgets import BUDGET_FIELDS, budget_rows
from .jobs.execution import Execution, check_execution
from .run.outputs import STUDY_FOLDER
from .run.paired_trials import trial_seed
from .run.runner import RunSpec

STUDY_FILE = "study.json"
FAILURES_FILE = jobs.FAILURES_FILE
BUDGET_COLUMNS = ("env", "algorithm", "trial", *BUDGET_FIELDS)

# The TOML schema: section -> key -> (expected type, description of that type); the [run]
# table's is the declaration of the run settings (omopso_rl.core.run_settings).
_INT, _STR = (int,), (str,)
SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "study": {
        "name": (_STR, "a string"),
        "seed": (_INT, "an integer"),
        "environments": ((list,), "a list of environment ids"),
        "algorithms": ((list,), "a list of algorithm names"),
        "trials": (_INT, "an integer"),
        "paired": ((bool,), "true or false"),
    },
    "run": {name: setting.schema for name, setting in RUN_SETTINGS.items()},
    "execution": {
        "workers": (_INT, "an integer"),
        "executor": (_STR, "a string"),
        "address": (_STR, "a string"),
    },
}
SECTIONS = (*SCHEMA, "algorithm_options")
# ``evaluations``: a run's budget in evaluations instead of ``generations``, as in a
# sensitivity file: the generations are ``evaluations // pop_size - 1`` (docs/study.md).
BUDGET_KEY = {"evaluations": (_INT, "an integer")}
RUN_TABLE = {**SCHEMA["run"], **BUDGET_KEY}


@dataclass(frozen=True)
class Job:
    """One run of a study."""

    env_id: str
    algorithm: str
    trial: int
    seed: int
    trial_seed: int | None = None  # a paired study's trial seed (omopso_rl.run.paired_trials)

    @property
    def label(self) -> str:
        return f"{self.env_id} {self.algorithm} trial {self.trial}"

    def folder(self, out: Path) -> Path:
        algorithm = folder_name(self.algorithm)
        return Path(out) / "runs" / self.env_id / algorithm / f"trial_{self.trial:02d}"


@dataclass(frozen=True)
class Study(RunSettings):
    """The resolved settings of a study: its own, and the run settings its jobs share
    (:class:`~omopso_rl.core.run_settings.RunSettings`, keyword-only)."""

    name: str
    seed: int
    environments: tuple[str, ...]
    algorithms: tuple[str, ...]
    trials: int
    algorithm_options: dict[str, dict] = field(default_factory=dict)
    paired: bool = False
    # Execution: where and how wide the jobs run; never changes a result.
    workers: int | None = None
    executor: str = "local"
    address: str | None = None
    engine_given: bool = field(default=False, compare=False)
    held_out_given: bool = field(default=False, compare=False)

    def identity(self) -> dict:
        """Every setting that decides a result (the content of ``study.json``'s ``identity``)."""
        data: dict = {
            "name": self.name,
            "seed": self.seed,
            "environments": list(self.environments),
            "algorithms": list(self.algorithms),
            "trials": self.trials,
        }
        for name, value in self.shared().items():
            if recorded(name, value):
                data[name] = list(value) if isinstance(value, tuple) else value
        data["algorithm_options"] = {
            name: dict(self.algorithm_options[name])
            for name in self.algorithms
            if self.algorithm_options.get(name)
        }
        if self.paired:  # an unpaired study keeps the identity it had before pairing existed
            data["paired"] = True
        return data

    def jobs(self) -> list[Job]:
        """Every job, trial by trial (so that a stopped study holds whole trials first)."""
        return [
            Job(
                env_id,
                algorithm,
                trial,
                derive_seed(self.seed, env_id, algorithm, trial),
                trial_seed(self.seed, env_id, trial) if self.paired else None,
            )
            for trial in range(self.trials)
            for env_id in self.environments
            for algorithm in self.algorithms
        ]

    def spec(self, job: Job) -> RunSpec:
        """The run of ``job``; evaluation on one worker, since the study runs jobs in parallel."""
        return RunSpec(
            env_id=job.env_id,
            algorithm=job.algorithm,
            seed=job.seed,
            workers=1,
            algorithm_options=dict(self.algorithm_options.get(job.algorithm, {})),
            trial=job.trial,
            trial_seed=job.trial_seed,
            **self.shared(),
        )


# --------------------------------------------------------------------------------------------
# Reading and checking a study file


def check_algorithm_options(source: str, options) -> None:
    """``[algorithm_options.NAME]``: one table per registered algorithm."""
    if not isinstance(options, dict):
        raise UserError(f"{source}: [algorithm_options] must hold one table per algorithm")
    for name, table in options.items():
        if name not in ALGORITHMS:  # a factory path or an installed package's algorithm
            try:
                check_algorithm(name)
            except UserError as error:
                if ":" in name:  # a factory that does not resolve: say why
                    raise UserError(f"{source}: {error}") from None
                raise UserError(
                    f"{source}: unknown algorithm in [algorithm_options.{name}]"
                ) from None
        if not isinstance(table, dict):
            raise UserError(f"{source}: [algorithm_options.{name}] must be a table")


def parse_study(text: str, source: str = "study file") -> dict:
    """The tables of a study file, checked for unknown sections, unknown keys and types."""
    data = load_toml(text, source, SECTIONS)
    for section, schema in {**SCHEMA, "run": RUN_TABLE}.items():
        check_table(source, section, data.get(section, {}), schema)
    check_algorithm_options(source, data.get("algorithm_options", {}))
    return data


def build_study(data: dict, source: str = "study file", overrides: dict | None = None) -> Study:
    """A checked :class:`Study` from parsed tables and command-line ``overrides`` (non-None)."""
    head = dict(data.get("study", {}))
    run = dict(data.get("run", {}))
    execution = dict(data.get("execution", {}))
    overrides = dict(overrides or {})
    given_options = overrides.pop("algorithm_options", None) or []
    options = _with_options(data.get("algorithm_options", {}), given_options)
    optioned = {algorithm for (algorithm, _), _ in given_options}
    if overrides.get("generations") is not None:  # the command line's budget replaces the file's
        run.pop("evaluations", None)
    for key, value in overrides.items():
        if value is None:
            continue
        section = next(s for s in SCHEMA if key in SCHEMA[s])
        {"study": head, "run": run, "execution": execution}[section][key] = value
    for key in ("seed", "environments", "algorithms", "trials"):
        if key not in head:
            raise UserError(f"{source}: [study] needs {key!r}")
    given = {key for key, value in (overrides or {}).items() if value is not None}
    # a mistake in --envs or --algorithms is the command line's, not the file's
    where = {
        key: option if key in given else source
        for key, option in (("environments", "--envs"), ("algorithms", "--algorithms"))
    }
    environments = check_names(where["environments"], "study.environments", head["environments"])
    algorithms = check_names(where["algorithms"], "study.algorithms", head["algorithms"])
    for env_id in environments:
        try:
            if not is_test_problem(env_id):  # pymoo's test problems run like environments
                check_env_id(env_id)
        except UserError as error:
            raise UserError(f"{where['environments']}: {error}") from None
    for name in algorithms:
        try:
            check_algorithm(name)
        except UserError as error:
            raise UserError(f"{where['algorithms']}: {error}") from None
    if head["trials"] < 1:
        raise UserError(f"{source}: study.trials must be at least 1, got {head['trials']}")
    if head["seed"] < 0:
        raise UserError(f"{source}: study.seed must be non-negative, got {head['seed']}")
    run = _budget(run, source)
    try:
        settings = checked(run, "run")
    except UserError as error:
        raise UserError(f"{source}: {error}") from None
    engine = run.get("engine")
    executor, workers = check_execution(source, execution)
    for name in options:
        if name not in algorithms and name in optioned:
            raise UserError(
                f"--option {name}.KEY=VALUE: {name} is not an algorithm of this study "
                f"({', '.join(algorithms)})"
            )
    unused = [name for name in options if name not in algorithms]
    if unused:
        print(
            f"omopso-rl: warning: {source}: [algorithm_options] of {', '.join(unused)} "
            f"ignored: not an algorithm of this study ({', '.join(algorithms)})",
            file=sys.stderr,
        )
    study = Study(
        name=head.get("name", Path(source).stem),
        seed=head["seed"],
        environments=environments,
        algorithms=algorithms,
        trials=head["trials"],
        algorithm_options={name: dict(options.get(name, {})) for name in algorithms},
        paired=head.get("paired", False),
        workers=workers,
        executor=executor,
        address=execution.get("address"),
        engine_given=engine is not None,
        held_out_given="held_out_episodes" in run,
        **{**settings, "engine": engine or DEFAULT_ENGINE},
    )
    _check_run_settings(study, source)
    return study


def _with_options(options: dict, given: list | None) -> dict:
    """The file's ``[algorithm_options]`` with the ``--option ALGORITHM.KEY=VALUE`` of the
    command line (``((algorithm, key), value)`` pairs) over them."""
    merged = {
        name: dict(table) if isinstance(table, dict) else table for name, table in options.items()
    }
    for (algorithm, key), value in given or ():
        table = merged.setdefault(algorithm, {})
        if isinstance(table, dict):
            table[key] = value
    return merged


def _budget(run: dict, source: str) -> dict:
    """The ``[run]`` table with a budget ``evaluations`` turned into its generations: as many
    after the initial population as fit (``evaluations // pop_size - 1``, as a sensitivity
    file's); both given is a mistake."""
    if "evaluations" not in run:
        return run
    run = dict(run)
    evaluations = run.pop("evaluations")
    if "generations" in run:
        raise UserError(f"{source}: [run] gives both generations and evaluations; choose one")
    pop_size = run.get("pop_size", RUN_SETTINGS["pop_size"].default)
    if not isinstance(pop_size, int) or isinstance(pop_size, bool):
        return run  # its own check says what is wrong with it
    if evaluations < pop_size:
        raise UserError(
            f"{source}: run.evaluations must be at least pop_size ({pop_size}, the initial "
            f"population), got {evaluations}"
        )
    return {**run, "generations": evaluations // pop_size - 1}


# Driver memory per job of a study (its Job, RunSpec and bookkeeping), for the size check.
JOB_BYTES = 4096


def _check_run_settings(study: Study, source: str) -> None:
    """Fail now, with the file named, on any setting a run would reject later, and on a study
    whose runs cannot fit in memory."""
    try:
        n_jobs = len(study.environments) * len(study.algorithms) * study.trials
        available = available_memory()
        if n_jobs * JOB_BYTES > available:
            raise UserError(
                f"{n_jobs:,} jobs need about {format_bytes(n_jobs * JOB_BYTES)} of memory to "
                f"plan, more than the {format_bytes(available)} available; use fewer trials"
            )
        for env_id in study.environments:
            for name in study.algorithms:
                study.spec(Job(env_id, name, 0, 0)).check_settings()
    except UserError as error:
        raise UserError(f"{source}: {error}") from None


def job_memory(study: Study) -> int:
    """The memory estimate of the study's largest job (bytes)."""
    return max(
        spec_memory(study.spec(Job(env_id, study.algorithms[0], 0, 0))).total
        for env_id in study.environments
    )


def load_study(path: str | Path, overrides: dict | None = None) -> Study:
    """Read, check and resolve the study file ``path``."""
    text = read_text(path, "study file")
    return build_study(parse_study(text, str(path)), str(path), overrides)


# --------------------------------------------------------------------------------------------
# The study folder (the job service is omopso_rl.jobs.service)


def open_folder(study: Study, out: Path, source: str | None = None) -> Study:
    """Create ``out`` for ``study``, or check that it was started with the same settings.

    An engine not given explicitly is taken from the folder, so that a change of the default
    engine does not stop a study from resuming; so is the number of held-out episodes, 0 for a
    folder started before studies had them. More trials than the folder was started with extend
    it (each trial's jobs have seeds of their own, so the runs it holds stay what they are).
    """
    theirs = jobs.stored_identity(out, STUDY_FILE)
    if theirs is not None and not study.engine_given and theirs.get("engine") in ENGINES:
        study = replace(study, engine=theirs["engine"])
    if theirs is not None and not study.held_out_given:
        stored = theirs.get("held_out_episodes", 0)
        if isinstance(stored, int) and not isinstance(stored, bool):
            study = replace(study, held_out_episodes=stored)
    identity = study.identity()
    if theirs is not None and "held_out_episodes" not in theirs and not study.held_out_episodes:
        del identity["held_out_episodes"]  # a folder from before the setting: runs without
    jobs.open_folder(
        out, identity, STUDY_FILE, kind="study", source=source, growable=frozenset({"trials"})
    )
    return study


def _budget_key(job: Job) -> dict:
    return {"env": job.env_id, "algorithm": job.algorithm, "trial": job.trial}


# A study's folder, for the job service (omopso_rl.jobs.service).
FOLDER = jobs.FolderKind(STUDY_FILE, "study", STUDY_FOLDER, "study", BUDGET_COLUMNS, _budget_key)


def budget_order(study: Study) -> list[Job]:
    """The jobs as ``budgets.csv`` lists them: by environment, algorithm, trial."""
    env_rank = {env_id: i for i, env_id in enumerate(study.environments)}
    algorithm_rank = {name: i for i, name in enumerate(study.algorithms)}
    return sorted(
        study.jobs(), key=lambda j: (env_rank[j.env_id], algorithm_rank[j.algorithm], j.trial)
    )


def budgets(study: Study, out: Path) -> list[dict]:
    """The final evaluations, episodes and steps of every finished run of the study."""
    return budget_rows(budget_order(study), out, _budget_key)


def budget_table(rows: list[dict]) -> str:
    """Budgets side by side: one line per environment and algorithm (steps: mean over trials)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["algorithm"]), []).append(row)
    header = ("env", "algorithm", "trials", "evaluations", "episodes", "steps (mean)")
    lines = [header]
    for (env, algorithm), group in groups.items():
        evaluations = sorted({r["evaluations"] for r in group})
        episodes = sorted({r["episodes"] for r in group})
        steps = sum(r["steps"] for r in group) / len(group)
        lines.append(
            (
                env,
                algorithm,
                str(len(group)),
                "/".join(map(str, evaluations)),
                "/".join(map(str, episodes)),
                f"{steps:.0f}",
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(
            cell.ljust(w) if i < 2 else cell.rjust(w)
            for i, (cell, w) in enumerate(zip(line, widths, strict=True))
        )
        for line in lines
    )


# --------------------------------------------------------------------------------------------
# Running


def check_reuse(folders: Sequence[str | Path], out: str | Path) -> list[Path]:
    """The study folders ``folders`` to copy runs from, checked: each must exist, be a study
    folder (it holds ``study.json``) and not be ``out`` itself."""
    checked_folders = []
    for folder in map(Path, folders):
        if not (folder / STUDY_FILE).is_file():
            raise UserError(f"--reuse {folder}: not a study folder (it has no {STUDY_FILE})")
        if Path(out).exists() and folder.resolve() == Path(out).resolve():
            raise UserError(f"--reuse {folder}: that is the study folder itself")
        checked_folders.append(folder)
    return checked_folders


def job_entry(study: Study, job: Job) -> dict:
    """What each run's ``config.json`` says of its study (under ``"study"``)."""
    entry: dict = {"name": study.name, "seed": study.seed, "job_seed": job.seed}
    if job.trial_seed is not None:
        entry.update(paired=True, trial_seed=job.trial_seed)
    return entry


def run_study(
    study: Study,
    out: str | Path,
    *,
    source: str | None = None,
    quiet: bool = False,
    executor=None,
    progress=None,
    reuse: Sequence[Path] = (),
    shard: tuple[int, int] | None = None,
) -> jobs.JobsResult:
    """Run every job of ``study`` that has no run folder in ``out`` yet; write each as it ends
    (:func:`omopso_rl.jobs.service.run_folder`: one process at a time, the folder locked). A job whose
    run a study folder of ``reuse`` already holds, with the same settings and package
    versions, has that run copied instead of run again (its seed depends only on the study's
    seed, environment, algorithm and trial). ``shard = (i, n)`` runs only the jobs ``i``,
    ``i + n``, ``i + 2n``, ... of the study's order (:func:`shard_jobs`): n such jobs, one per
    shard, each into a folder of its own, make the whole study (docs/study.md, "A cluster
    without Ray")."""

    def open_jobs(folder: Path) -> jobs.JobSet:
        opened = open_folder(study, folder, source)
        chosen = shard_jobs(opened.jobs(), shard)
        return jobs.JobSet(
            chosen,
            opened.spec,
            Execution(opened.executor, opened.workers, opened.address),
            lambda: job_memory(opened),
            lambda job: job_entry(opened, job),
            budget_order=[job for job in budget_order(opened) if job in chosen],
        )

    return jobs.run_folder(
        out, FOLDER, open_jobs, quiet=quiet, executor=executor, progress=progress, reuse=reuse
    )


def shard_jobs(all_jobs: list[Job], shard: tuple[int, int] | None) -> list[Job]:
    """The jobs of shard ``(i, n)``: every ``n``-th job of the study's order from the ``i``-th
    (all of them without a shard); the ``n`` shards share out every job once."""
    if shard is None:
        return all_jobs
    index, count = shard
    if not (count >= 1 and 0 <= index < count):
        raise UserError(f"shard {index}/{count}: expected I/N with 0 <= I < N")
    return [job for k, job in enumerate(all_jobs) if k % count == index]
