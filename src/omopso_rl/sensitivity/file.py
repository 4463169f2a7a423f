"""A sensitivity file: its tables, its parameters, and every check made before any run.

The file names the algorithms, the problems with their run budgets, the parameters with their
ranges, the method and its size, and the replicate seeds (docs/sensitivity.md). Every mistake
is one line naming the file, raised before anything runs: an unknown key, algorithm, problem
or parameter, a range that is not ``[low, high]``, an integer parameter whose range holds no
integer, an end of a range (or a point of the design) that the algorithm refuses
(:mod:`.checks`). What the file resolves to is :mod:`.model`'s; its design is :mod:`.design`'s.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from ..algorithms.registry import check_algorithm, kind
from ..core.envs import check_env_id, describe
from ..core.errors import UserError, renamed_key
from ..core.run_settings import checked
from ..core.testproblems import TEST_PROBLEMS, is_test_problem
from ..core.testproblems import n_objectives as test_problem_objectives
from ..core.tomlfile import check_names, check_table, load_toml, read_text
from ..jobs.execution import check_execution
from ..run.runner import RunSpec
from ..study import SCHEMA as STUDY_SCHEMA
from ..study import check_algorithm_options
from .checks import algorithm_defaults, check_design, check_ends, resolve_pairs
from .design import draw_design
from .model import ELEMENTS, METHODS, RUN_PARAMETERS, Job, Parameter, Sensitivity, generations_for

__all__ = [
    "RUN_PARAMETERS",
    "SCHEMA",
    "Job",
    "Parameter",
    "Sensitivity",
    "build",
    "load",
    "parse",
]

_INT, _STR = (int,), (str,)
SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "sensitivity": {
        "name": (_STR, "a string"),
        "seed": (_INT, "an integer"),
        "algorithms": ((list,), "a list of algorithm names"),
        "environments": ((list,), "a list of environment ids or test problem names"),
        "problems": ((list,), "a list of environment ids or test problem names"),  # old name
        "replicates": (_INT, "an integer"),
        "method": (_STR, "a string"),
        "trajectories": (_INT, "an integer"),
        "levels": (_INT, "an integer"),
        "samples": (_INT, "an integer"),
    },
    # A study's run settings, and ``evaluations``: a budget per run that fixes the generations
    # from the swarm size (``evaluations // pop_size - 1``), so that a larger swarm gets fewer.
    "run": {**STUDY_SCHEMA["run"], "evaluations": (_INT, "an integer")},
    "execution": STUDY_SCHEMA["execution"],
}
SECTIONS = (*SCHEMA, "environments", "problems", "parameters", "algorithm_options")


def parse(text: str, source: str = "sensitivity file") -> dict:
    """The tables of a sensitivity file, checked for unknown sections and keys and for types."""
    data = load_toml(text, source, SECTIONS)
    for section, schema in SCHEMA.items():
        check_table(source, section, data.get(section, {}), schema)
    data = _renamed(data, source)
    environments = data.get("environments", {})
    if not isinstance(environments, dict):
        raise UserError(
            f"{source}: [environments] must hold one table of run settings per environment"
        )
    for problem, table in environments.items():
        check_table(source, f"environments.{problem}", table, SCHEMA["run"])
    check_algorithm_options(source, data.get("algorithm_options", {}))
    if not isinstance(data.get("parameters", {}), dict):
        raise UserError(f"{source}: [parameters] must be a table of ranges")
    return data


def _renamed(data: dict, source: str) -> dict:
    """The tables with the old name ``problems`` (of ``[sensitivity]`` and of the per-environment
    tables) read as ``environments``, the study file's name, with one deprecation line each."""
    data = renamed_key(data, "problems", "environments", source, "")
    if isinstance(data.get("sensitivity"), dict):
        head = renamed_key(data["sensitivity"], "problems", "environments", source, "sensitivity")
        data = {**data, "sensitivity": head}
    return data


def _flatten(table: dict, prefix: str = "") -> dict[str, object]:
    """``{"inertia": {"start": [..]}}`` -> ``{"inertia.start": [..]}``; a range table stays."""
    flat = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and "range" not in value:
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _parameter(source: str, name: str, value) -> Parameter:
    where = f"{source}: parameters.{name}"
    integer = False
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"range", "integer"})
        if unknown:
            raise UserError(f"{where}: unknown key {unknown[0]!r} (known: range, integer)")
        integer = value.get("integer", False)
        if not isinstance(integer, bool):
            raise UserError(f"{where}.integer must be true or false, got {integer!r}")
        value = value["range"]
    if not (isinstance(value, list) and len(value) == 2 and all(_number(v) for v in value)):
        raise UserError(f"{where} must be a range [low, high] of two finite numbers, got {value!r}")
    low, high = float(value[0]), float(value[1])
    if not low < high:
        raise UserError(f"{where}: a range needs low < high, got {value!r}")
    parts = name.split(".")
    if len(parts) > 2 or (len(parts) == 2 and parts[1] not in ELEMENTS):
        raise UserError(
            f"{where}: an element of a pair is NAME.start or NAME.end (or .low / .high), "
            f"not {name!r}"
        )
    if parts[0] in RUN_PARAMETERS:
        if len(parts) == 2:
            raise UserError(f"{where}: {parts[0]} is a number, not a pair")
        integer = True
    if integer and math.ceil(low) > math.floor(high):
        raise UserError(f"{where}: an integer parameter's range {value!r} holds no integer")
    return Parameter(name, low, high, integer)


def _check_problem(source: str, problem: str) -> int:
    """The number of objectives of ``problem`` (a test problem or an environment id)."""
    if is_test_problem(problem):  # a name checked as the file is read: no problem is built
        return test_problem_objectives(problem)
    try:
        check_env_id(problem)
        return describe(problem)[2]
    except UserError as error:
        raise UserError(
            f"{source}: {error}; test problems are {', '.join(TEST_PROBLEMS)}"
        ) from None


def _run_settings(source: str, where: str, run: dict) -> dict:
    """RunSpec fields from a ``[run]``-like table (defaults: the paper's settings), with the
    budget ``evaluations`` (None: the generations are given)."""
    if "evaluations" in run and "generations" in run:
        raise UserError(f"{source}: {where} gives both generations and evaluations; choose one")
    evaluations = run.get("evaluations")
    if evaluations is not None and evaluations < 2:
        raise UserError(f"{source}: {where}.evaluations must be at least 2, got {evaluations}")
    try:
        settings = checked({k: v for k, v in run.items() if k != "evaluations"}, where)
    except UserError as error:
        raise UserError(f"{source}: {error}") from None
    return {"pop_size": settings.pop("pop_size"), "evaluations": evaluations, **settings}


def _check_run(source: str, problem: str, algorithm: str, settings: dict) -> None:
    """Every check a run of ``problem`` would make on its settings, made now."""
    settings = dict(settings)
    evaluations = settings.pop("evaluations")
    if evaluations is not None:
        settings["generations"] = max(0, generations_for(evaluations, settings["pop_size"]))
    try:
        RunSpec(env_id=problem, algorithm=algorithm, **settings).check_settings()
    except UserError as error:
        raise UserError(f"{source}: {problem}: {error}") from None


def build(
    data: dict, source: str = "sensitivity file", overrides: dict | None = None
) -> Sensitivity:
    """A checked :class:`Sensitivity` (design drawn and checked) from the parsed tables."""
    data = _renamed(data, source)
    head = dict(data.get("sensitivity", {}))
    execution = dict(data.get("execution", {}))
    for key, value in (overrides or {}).items():
        if value is not None:
            execution[key] = value
    for key in ("seed", "algorithms", "environments"):
        if key not in head:
            raise UserError(f"{source}: [sensitivity] needs {key!r}")
    algorithms = check_names(source, "sensitivity.algorithms", head["algorithms"])
    problems = check_names(source, "sensitivity.environments", head["environments"])
    for name in algorithms:
        try:
            check_algorithm(name)
        except UserError as error:
            raise UserError(f"{source}: {error}") from None
        if kind(name) != "population":
            raise UserError(
                f"{source}: {name} trains on its own; a sensitivity analysis takes pymoo "
                "Algorithms (their options are checked by building them)"
            )
    n_obj = {problem: _check_problem(source, problem) for problem in problems}
    tables = data.get("environments", {})
    for problem in tables:
        if problem not in problems:
            raise UserError(
                f"{source}: [environments.{problem}] names one not in sensitivity.environments"
            )
    if head["seed"] < 0:
        raise UserError(f"{source}: sensitivity.seed must be non-negative, got {head['seed']}")
    replicates = head.get("replicates", 1)
    if replicates < 1:
        raise UserError(f"{source}: sensitivity.replicates must be at least 1, got {replicates}")
    method = head.get("method", "morris")
    if method not in METHODS:
        raise UserError(f"{source}: unknown method {method!r}; choose one of {', '.join(METHODS)}")
    for key, other in (("trajectories", "sobol"), ("levels", "sobol"), ("samples", "morris")):
        if key in head and method == other:
            raise UserError(
                f"{source}: sensitivity.{key} is a setting of another method than {method}"
            )
    trajectories, levels, samples = (
        head.get(k, d) for k, d in (("trajectories", 10), ("levels", 4), ("samples", 64))
    )
    if trajectories < 2:
        raise UserError(
            f"{source}: sensitivity.trajectories must be at least 2, got {trajectories}"
        )
    if levels < 2 or levels % 2:
        raise UserError(f"{source}: sensitivity.levels must be an even number >= 2, got {levels}")
    if samples < 2 or samples & (samples - 1):
        raise UserError(f"{source}: sensitivity.samples must be a power of two >= 2, got {samples}")
    executor, workers = check_execution(source, execution)

    base = dict(data.get("run", {}))
    runs = {}
    for problem in problems:
        where = f"environments.{problem}" if problem in tables else "run"
        runs[problem] = _run_settings(source, where, {**base, **tables.get(problem, {})})
        for algorithm in algorithms:
            _check_run(source, problem, algorithm, runs[problem])
    pop_sizes = {settings["pop_size"] for settings in runs.values()}
    if len(pop_sizes) > 1:
        raise UserError(
            f"{source}: pop_size must be the same for every problem (it may be a parameter)"
        )

    flat = _flatten(data.get("parameters", {}))
    if not flat:
        raise UserError(f"{source}: [parameters] names no parameter")
    parameters = tuple(_parameter(source, name, value) for name, value in flat.items())
    options = {a: dict(data.get("algorithm_options", {}).get(a, {})) for a in algorithms}
    options_seen = [p.option for p in parameters]
    for parameter in parameters:
        if parameter.element is None and options_seen.count(parameter.option) > 1:
            raise UserError(f"{source}: parameters.{parameter.name} is given whole and by element")
    for algorithm in algorithms:
        for parameter in parameters:
            if parameter.option in options[algorithm]:
                raise UserError(
                    f"{source}: {parameter.option} is both a parameter and a fixed option "
                    f"in [algorithm_options.{algorithm}]"
                )

    sensitivity = Sensitivity(
        name=head.get("name", Path(source).stem),
        seed=head["seed"],
        algorithms=algorithms,
        problems=problems,
        parameters=parameters,
        runs=runs,
        method=method,
        replicates=replicates,
        trajectories=trajectories,
        levels=levels,
        samples=samples,
        algorithm_options=options,
        workers=workers,
        executor=executor,
        address=execution.get("address"),
    )
    sensitivity = resolve_pairs(sensitivity, source, n_obj)
    sensitivity = replace(sensitivity, algorithm_defaults=algorithm_defaults(sensitivity))
    check_ends(sensitivity, source, n_obj)
    sensitivity = replace(sensitivity, design=draw_design(sensitivity, source))
    check_design(sensitivity, source, n_obj)
    return sensitivity


def load(path: str | Path, overrides: dict | None = None) -> Sensitivity:
    """Read, check and resolve the sensitivity file ``path`` (its design drawn and checked)."""
    text = read_text(path, "sensitivity file")
    return build(parse(text, str(path)), str(path), overrides)
