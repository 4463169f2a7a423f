"""A sensitivity file: its tables, its parameters, and every check made before any run.

The file names the algorithms, the problems with their run budgets, the parameters with their
ranges, the method and its size, and the replicate seeds (docs/sensitivity.md). Every mistake
is one line naming the file, raised before anything runs: an unknown key, algorithm, problem
or parameter, a range that is not ``[low, high]``, an integer parameter whose range holds no
integer, an end of a range (or a point of the design) that the algorithm refuses.

A parameter is a run setting (``pop_size``, an integer), an algorithm option (``c1``,
``mutation_probability``, ...), or one element of an option that is a pair: ``inertia.start``
and ``inertia.end`` (also written ``.low`` / ``.high``: the first and second element) change
one end of OMOPSO's inertia and keep the other at the algorithm's value. A scalar given for a
pair option (``c1`` for OMOPSO-RL+, whose default is the range (1.5, 2.5)) makes it a constant.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..algorithms.registry import check_algorithm, folder_name, kind, make_algorithm
from ..envs import check_env_id, describe
from ..errors import UserError
from ..evaluation import DEFAULT_ENGINE, ENGINES
from ..executors import check_execution
from ..heldout import DEFAULT_EPISODES as DEFAULT_HELD_OUT_EPISODES
from ..runner import RunSpec
from ..seeding import derive_seed
from ..study import SCHEMA as STUDY_SCHEMA
from ..study import check_algorithm_options
from ..testproblems import TEST_PROBLEMS, is_test_problem
from ..testproblems import n_objectives as test_problem_objectives
from ..tomlfile import check_table, load_toml

METHODS = ("morris", "sobol")
ELEMENTS = {"start": 0, "low": 0, "end": 1, "high": 1}
RUN_PARAMETERS = ("pop_size",)  # run settings that may be parameters (all integers)

_INT, _STR = (int,), (str,)
SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "sensitivity": {
        "name": (_STR, "a string"),
        "seed": (_INT, "an integer"),
        "algorithms": ((list,), "a list of algorithm names"),
        "problems": ((list,), "a list of environment ids or test problem names"),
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
SECTIONS = (*SCHEMA, "problems", "parameters", "algorithm_options")


@dataclass(frozen=True)
class Parameter:
    """One input of the analysis: a range, and what it sets (a run setting or an option)."""

    name: str  # as written: "c1", "inertia.start", "pop_size"
    low: float
    high: float
    integer: bool = False

    @property
    def option(self) -> str:
        return self.name.split(".")[0]

    @property
    def element(self) -> int | None:
        parts = self.name.split(".")
        return ELEMENTS[parts[1]] if len(parts) == 2 else None

    def value(self, x: float) -> float | int:
        """The value a run gets for the design value ``x`` (integers rounded, half to even)."""
        if self.integer:
            return int(min(max(round(float(x)), math.ceil(self.low)), math.floor(self.high)))
        return float(x)

    def identity(self) -> dict:
        return {"name": self.name, "low": self.low, "high": self.high, "integer": self.integer}


@dataclass(frozen=True)
class Job:
    """One run of the analysis: a design point's replicate on one problem, by one algorithm."""

    algorithm: str
    problem: str
    point: int
    replicate: int
    seed: int

    @property
    def label(self) -> str:
        return f"{self.problem} {self.algorithm} point {self.point} replicate {self.replicate}"

    def folder(self, out: Path) -> Path:
        return (
            Path(out)
            / "runs"
            / self.problem
            / folder_name(self.algorithm)
            / f"point_{self.point:04d}"
            / f"replicate_{self.replicate:02d}"
        )


@dataclass(frozen=True)
class Sensitivity:
    """The resolved settings of a sensitivity analysis (``design`` filled in by the sampler)."""

    name: str
    seed: int
    algorithms: tuple[str, ...]
    problems: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    runs: dict[str, dict]  # problem -> run settings (RunSpec fields)
    method: str = "morris"
    replicates: int = 1
    trajectories: int = 10
    levels: int = 4
    samples: int = 64
    algorithm_options: dict[str, dict] = field(default_factory=dict)
    pairs: dict[str, dict[str, list[float]]] = field(default_factory=dict)  # alg -> option -> pair
    # alg -> its own hyper-parameters as built with the fixed options (OMOPSO's dataclass), so
    # that a change of an algorithm's defaults makes another analysis, never a mixed folder
    algorithm_defaults: dict[str, dict] = field(default_factory=dict)
    design: np.ndarray | None = field(default=None, compare=False)  # (points, parameters)
    workers: int | None = None
    executor: str = "local"
    address: str | None = None

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def salib_problem(self) -> dict:
        """The problem definition SALib's samplers and analysers take."""
        return {
            "num_vars": len(self.parameters),
            "names": self.names,
            "bounds": [[p.low, p.high] for p in self.parameters],
        }

    @property
    def size(self) -> int:
        """Trajectories (Morris) or base samples (Sobol)."""
        return self.trajectories if self.method == "morris" else self.samples

    def identity(self) -> dict:
        """Every setting that decides a result, the design included (as its SHA-256)."""
        import hashlib

        data = {
            "name": self.name,
            "seed": self.seed,
            "algorithms": list(self.algorithms),
            "problems": list(self.problems),
            "parameters": [p.identity() for p in self.parameters],
            "runs": {problem: dict(self.runs[problem]) for problem in self.problems},
            "method": self.method,
            "replicates": self.replicates,
            "algorithm_options": {
                a: dict(self.algorithm_options.get(a, {})) for a in self.algorithms
            },
            "pairs": {a: dict(self.pairs.get(a, {})) for a in self.algorithms},
            "algorithm_defaults": {
                a: dict(self.algorithm_defaults.get(a, {})) for a in self.algorithms
            },
        }
        if self.method == "morris":
            data.update(trajectories=self.trajectories, levels=self.levels)
        else:
            data["samples"] = self.samples
        if self.design is not None:
            data["design_sha256"] = hashlib.sha256(
                np.ascontiguousarray(self.design, dtype=np.float64).tobytes()
            ).hexdigest()
        return json.loads(json.dumps(data))  # as stored: tuples become lists

    def options_at(self, algorithm: str, row) -> tuple[int, dict]:
        """``(pop_size, algorithm options)`` of ``algorithm`` at the design row ``row``."""
        pop_size = self.runs[self.problems[0]]["pop_size"]
        options = dict(self.algorithm_options.get(algorithm, {}))
        for parameter, x in zip(self.parameters, row, strict=True):
            value = parameter.value(x)
            if parameter.option in RUN_PARAMETERS:
                pop_size = value
            elif parameter.element is None:
                options[parameter.option] = value
            else:
                pair = list(options.get(parameter.option, self.pairs[algorithm][parameter.option]))
                pair[parameter.element] = value
                options[parameter.option] = pair
        return pop_size, options

    def jobs(self) -> list[Job]:
        """Every job, algorithm by algorithm, then replicate by replicate (a stopped analysis
        holds whole algorithms and replicates first)."""
        if self.design is None:
            raise ValueError("the design has not been drawn")
        return [
            Job(
                algorithm,
                problem,
                point,
                replicate,
                derive_seed(self.seed, algorithm, problem, point, replicate),
            )
            for algorithm in self.algorithms
            for replicate in range(self.replicates)
            for problem in self.problems
            for point in range(len(self.design))
        ]

    def spec(self, job: Job) -> RunSpec:
        """The run of ``job`` (evaluation on one worker: the jobs run in parallel)."""
        settings = dict(self.runs[job.problem])
        assert self.design is not None  # a job comes from jobs(), of a drawn design
        pop_size, options = self.options_at(job.algorithm, self.design[job.point])
        settings["pop_size"] = pop_size
        evaluations = settings.pop("evaluations")
        if evaluations is not None:
            settings["generations"] = generations_for(evaluations, pop_size)
        return RunSpec(
            env_id=job.problem,
            algorithm=job.algorithm,
            seed=job.seed,
            workers=1,
            algorithm_options=options,
            trial=job.replicate,
            **settings,
        )


def generations_for(evaluations: int, pop_size: int) -> int:
    """Generations after the initial one that fit ``evaluations`` with ``pop_size`` each."""
    return evaluations // pop_size - 1


# --------------------------------------------------------------------------------------------
# Reading the file


def parse(text: str, source: str = "sensitivity file") -> dict:
    """The tables of a sensitivity file, checked for unknown sections and keys and for types."""
    data = load_toml(text, source, SECTIONS)
    for section, schema in SCHEMA.items():
        check_table(source, section, data.get(section, {}), schema)
    problems = data.get("problems", {})
    if not isinstance(problems, dict):
        raise UserError(f"{source}: [problems] must hold one table of run settings per problem")
    for problem, table in problems.items():
        check_table(source, f"problems.{problem}", table, SCHEMA["run"])
    check_algorithm_options(source, data.get("algorithm_options", {}))
    if not isinstance(data.get("parameters", {}), dict):
        raise UserError(f"{source}: [parameters] must be a table of ranges")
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


def _names(source: str, key: str, values) -> tuple[str, ...]:
    if not values or not all(isinstance(v, str) for v in values):
        raise UserError(f"{source}: {key} must be a non-empty list of strings")
    if len(set(values)) != len(values):
        raise UserError(f"{source}: {key} lists a name twice")
    return tuple(values)


def _check_problem(source: str, problem: str) -> int:
    """The number of objectives of ``problem`` (a test problem or an environment id)."""
    if is_test_problem(problem):
        return test_problem_objectives(problem)
    try:
        check_env_id(problem)
        return describe(problem)[2]
    except UserError as error:
        raise UserError(
            f"{source}: {error}; test problems are {', '.join(TEST_PROBLEMS)}"
        ) from None


def _run_settings(source: str, where: str, run: dict) -> dict:
    """RunSpec fields from a ``[run]``-like table (defaults: the paper's settings)."""
    hidden = run.get("hidden", [4, 4, 4])
    if not hidden or not all(
        isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden
    ):
        raise UserError(f"{source}: {where}.hidden must be a list of positive integers")
    bounds = run.get("bounds", [-1.0, 1.0])
    if len(bounds) != 2 or not all(_number(b) for b in bounds) or not bounds[0] < bounds[1]:
        raise UserError(f"{source}: {where}.bounds must be [low, high] with low < high")
    engine = run.get("engine", DEFAULT_ENGINE)
    if engine not in ENGINES:
        raise UserError(f"{source}: unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if "evaluations" in run and "generations" in run:
        raise UserError(f"{source}: {where} gives both generations and evaluations; choose one")
    evaluations = run.get("evaluations")
    if evaluations is not None and evaluations < 2:
        raise UserError(f"{source}: {where}.evaluations must be at least 2, got {evaluations}")
    return {
        "pop_size": run.get("pop_size", 20),
        "evaluations": evaluations,
        "generations": run.get("generations", 100),
        "episodes": run.get("episodes", 5),
        "max_episode_steps": run.get("max_episode_steps"),
        "hidden": tuple(hidden),
        "activation": run.get("activation", "tanh"),
        "bounds": (float(bounds[0]), float(bounds[1])),
        "gamma": float(run.get("gamma", 1.0)),
        "engine": engine,
        "held_out_episodes": run.get("held_out_episodes", DEFAULT_HELD_OUT_EPISODES),
    }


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


def _construct(
    algorithm: str, pop_size: int, n_obj: int, options: dict, evaluations: int | None = None
) -> None:
    """Build the algorithm, as a run would (its own checks decide what it accepts)."""
    if pop_size < 2:
        raise UserError(f"pop_size must be at least 2, got {pop_size}")
    if evaluations is not None and pop_size > evaluations:
        raise UserError(f"pop_size {pop_size} exceeds the budget of {evaluations} evaluations")
    make_algorithm(algorithm, pop_size, n_obj, dict(options))


def _default_pair(algorithm: str, option: str, pop_size: int, n_obj: int, options: dict):
    """The value of the pair option ``option`` of ``algorithm`` built with ``options``."""
    built = make_algorithm(algorithm, pop_size, n_obj, dict(options))
    value = getattr(getattr(built, "parameters", built), option, None)
    if isinstance(value, tuple | list) and len(value) == 2 and all(_number(v) for v in value):
        return [float(v) for v in value]
    return None


def build(
    data: dict, source: str = "sensitivity file", overrides: dict | None = None
) -> Sensitivity:
    """A checked :class:`Sensitivity` (design drawn and checked) from the parsed tables."""
    head = dict(data.get("sensitivity", {}))
    execution = dict(data.get("execution", {}))
    for key, value in (overrides or {}).items():
        if value is not None:
            execution[key] = value
    for key in ("seed", "algorithms", "problems"):
        if key not in head:
            raise UserError(f"{source}: [sensitivity] needs {key!r}")
    algorithms = _names(source, "sensitivity.algorithms", head["algorithms"])
    problems = _names(source, "sensitivity.problems", head["problems"])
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
    for problem in data.get("problems", {}):
        if problem not in problems:
            raise UserError(
                f"{source}: [problems.{problem}] names a problem not in sensitivity.problems"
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
        where = f"problems.{problem}" if problem in data.get("problems", {}) else "run"
        runs[problem] = _run_settings(
            source, where, {**base, **data.get("problems", {}).get(problem, {})}
        )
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
    sensitivity = _resolve_pairs(sensitivity, source, n_obj)
    sensitivity = replace(sensitivity, algorithm_defaults=_algorithm_defaults(sensitivity))
    _check_ends(sensitivity, source, n_obj)
    from .analysis import draw_design

    sensitivity = replace(sensitivity, design=draw_design(sensitivity, source))
    _check_design(sensitivity, source, n_obj)
    return sensitivity


def _resolve_pairs(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> Sensitivity:
    """Each algorithm's value of every pair option that a parameter addresses by element."""
    pop_size = sensitivity.runs[sensitivity.problems[0]]["pop_size"]
    objectives = next(iter(n_obj.values()))
    pairs: dict[str, dict[str, list[float]]] = {}
    for algorithm in sensitivity.algorithms:
        pairs[algorithm] = {}
        fixed = sensitivity.algorithm_options[algorithm]
        for parameter in sensitivity.parameters:
            if parameter.element is None or parameter.option in pairs[algorithm]:
                continue
            where = f"{source}: parameters.{parameter.name}"
            try:
                pair = _default_pair(algorithm, parameter.option, pop_size, objectives, fixed)
                if pair is None:  # an unknown option says so; a known one is no pair
                    _construct(algorithm, pop_size, objectives, {**fixed, parameter.option: 0.0})
            except UserError as error:
                raise UserError(f"{where}: {error}") from None
            if pair is None:
                raise UserError(
                    f"{where}: {parameter.option} of {algorithm} is not a pair of numbers; "
                    "give the whole option as the parameter"
                )
            pairs[algorithm][parameter.option] = pair
    return replace(sensitivity, pairs=pairs)


def _smallest_budget(sensitivity: Sensitivity) -> int | None:
    budgets = [r["evaluations"] for r in sensitivity.runs.values() if r["evaluations"] is not None]
    return min(budgets) if budgets else None


def _json_value(value):
    """A hyper-parameter's value as JSON holds it (tuples as lists, ±inf and NaN as text)."""
    if isinstance(value, tuple | list):
        return [_json_value(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _algorithm_defaults(sensitivity: Sensitivity) -> dict[str, dict]:
    """Each algorithm's own hyper-parameters, built with its fixed options (where it has a
    dataclass of them, as OMOPSO does)."""
    import dataclasses

    pop_size = sensitivity.runs[sensitivity.problems[0]]["pop_size"]
    found = {}
    for algorithm in sensitivity.algorithms:
        options = sensitivity.algorithm_options.get(algorithm, {})
        built = make_algorithm(algorithm, pop_size, 2, dict(options))
        own = getattr(built, "parameters", None)
        if dataclasses.is_dataclass(own):
            found[algorithm] = {
                f.name: _json_value(getattr(own, f.name)) for f in dataclasses.fields(own)
            }
        else:
            found[algorithm] = {}
    return found


def _describe_row(sensitivity: Sensitivity, row) -> str:
    return ", ".join(
        f"{p.name}={p.value(x):g}" for p, x in zip(sensitivity.parameters, row, strict=True)
    )


def _check_ends(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> None:
    """Build each algorithm at both ends of each parameter's range, the others at default."""
    budget = _smallest_budget(sensitivity)
    for algorithm in sensitivity.algorithms:
        for parameter in sensitivity.parameters:
            for end, x in (("low", parameter.low), ("high", parameter.high)):
                alone = replace(sensitivity, parameters=(parameter,))
                pop_size, options = alone.options_at(algorithm, [x])
                for objectives in sorted(set(n_obj.values())):
                    try:
                        _construct(algorithm, pop_size, objectives, options, budget)
                    except UserError as error:
                        raise UserError(
                            f"{source}: parameters.{parameter.name} = "
                            f"[{parameter.low:g}, {parameter.high:g}]: {algorithm} refuses its "
                            f"{end} end {parameter.value(x):g}: {error}"
                        ) from None


def _check_design(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> None:
    """Build each algorithm at every point of the design, for every number of objectives."""
    budget = _smallest_budget(sensitivity)
    assert sensitivity.design is not None  # drawn before it is checked
    for algorithm in sensitivity.algorithms:
        for point, row in enumerate(sensitivity.design):
            pop_size, options = sensitivity.options_at(algorithm, row)
            for objectives in sorted(set(n_obj.values())):
                try:
                    _construct(algorithm, pop_size, objectives, options, budget)
                except UserError as error:
                    raise UserError(
                        f"{source}: design point {point} ({_describe_row(sensitivity, row)}) "
                        f"is refused by {algorithm}: {error}"
                    ) from None


def load(path: str | Path, overrides: dict | None = None) -> Sensitivity:
    """Read, check and resolve the sensitivity file ``path`` (its design drawn and checked)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"no such sensitivity file: {path}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"cannot read {path}: {error}") from None
    return build(parse(text, str(path)), str(path), overrides)
