"""A sensitivity analysis as resolved from its file: parameters, jobs and the run of a job.

A parameter is a run setting (``pop_size``, an integer), an algorithm option (``c1``,
``mutation_probability``, ...), or one element of an option that is a pair: ``inertia.start``
and ``inertia.end`` (also written ``.low`` / ``.high``: the first and second element) change
one end of OMOPSO's inertia and keep the other at the algorithm's value. A scalar given for a
pair option (``c1`` for OMOPSO-RL+, whose default is the range (1.5, 2.5)) makes it a constant.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..algorithms.registry import folder_name
from ..core.run_settings import recorded
from ..core.seeding import derive_seed
from ..run.runner import RunSpec

METHODS = ("morris", "sobol")
ELEMENTS = {"start": 0, "low": 0, "end": 1, "high": 1}
RUN_PARAMETERS = ("pop_size",)  # run settings that may be parameters (all integers)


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
        data = {
            "name": self.name,
            "seed": self.seed,
            "algorithms": list(self.algorithms),
            "problems": list(self.problems),
            "parameters": [p.identity() for p in self.parameters],
            "runs": {
                problem: {k: v for k, v in self.runs[problem].items() if recorded(k, v)}
                for problem in self.problems
            },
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
