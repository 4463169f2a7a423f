"""The checks of a sensitivity file that build its algorithms: the pair options a parameter
addresses by element, the algorithms' own defaults, both ends of each range and every point of
the design, each refused in one line naming the file."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np

from ..algorithms.registry import make_algorithm
from ..core.errors import UserError
from ..core.run_settings import SETTINGS
from .model import Sensitivity


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def construct(
    algorithm: str, pop_size: int, n_obj: int, options: dict, evaluations: int | None = None
) -> None:
    """Build the algorithm, as a run would (its own checks decide what it accepts)."""
    SETTINGS["pop_size"].check(pop_size)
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


def resolve_pairs(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> Sensitivity:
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
                    construct(algorithm, pop_size, objectives, {**fixed, parameter.option: 0.0})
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


def algorithm_defaults(sensitivity: Sensitivity) -> dict[str, dict]:
    """Each algorithm's own hyper-parameters, built with its fixed options (where it has a
    dataclass of them, as OMOPSO does)."""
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


def _construct_for_each(
    algorithm: str,
    pop_size: int,
    n_obj: dict[str, int],
    options: dict,
    budget: int | None,
    where: str,
) -> None:
    """Build ``algorithm`` for every number of objectives of ``n_obj``; a refusal is one line,
    ``where`` and then the algorithm's reason."""
    for objectives in sorted(set(n_obj.values())):
        try:
            construct(algorithm, pop_size, objectives, options, budget)
        except UserError as error:
            raise UserError(f"{where}: {error}") from None


def check_ends(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> None:
    """Build each algorithm at both ends of each parameter's range, the others at default."""
    budget = _smallest_budget(sensitivity)
    for algorithm in sensitivity.algorithms:
        for parameter in sensitivity.parameters:
            for end, x in (("low", parameter.low), ("high", parameter.high)):
                alone = replace(sensitivity, parameters=(parameter,))
                pop_size, options = alone.options_at(algorithm, [x])
                where = (
                    f"{source}: parameters.{parameter.name} = "
                    f"[{parameter.low:g}, {parameter.high:g}]: {algorithm} refuses its "
                    f"{end} end {parameter.value(x):g}"
                )
                _construct_for_each(algorithm, pop_size, n_obj, options, budget, where)


def check_design(sensitivity: Sensitivity, source: str, n_obj: dict[str, int]) -> None:
    """Build each algorithm at every point of the design, for every number of objectives."""
    budget = _smallest_budget(sensitivity)
    assert sensitivity.design is not None  # drawn before it is checked
    for algorithm in sensitivity.algorithms:
        for point, row in enumerate(sensitivity.design):
            pop_size, options = sensitivity.options_at(algorithm, row)
            where = (
                f"{source}: design point {point} ({_describe_row(sensitivity, row)}) "
                f"is refused by {algorithm}"
            )
            _construct_for_each(algorithm, pop_size, n_obj, options, budget, where)
