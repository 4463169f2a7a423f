"""Algorithms by name: the CLI, the study runner and the tests all iterate over this table."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from importlib import import_module

from pymoo.core.algorithm import Algorithm

from ..errors import UserError

# name -> (display name, "module:factory"[, kind]). The kind is "population" when left out:
# the factory takes (pop_size, n_obj, **options) and returns a pymoo Algorithm that the
# runner steps generation by generation. Kind "run": an adapter of an algorithm that trains
# on its own; "module:run" takes (RunSpec, progress) and returns a RunRecord, and the module
# has ``check(RunSpec)``, which refuses what it cannot run before a study starts. The order
# is the order of tables and figures.
ALGORITHMS: dict[str, tuple[str, ...]] = {
    "omopso": ("OMOPSO-RL", "omopso_rl.algorithms.registry:make_omopso"),
    "omopso-plus": ("OMOPSO-RL+", "omopso_rl.algorithms.registry:make_omopso_plus"),
    "nsga2": ("NSGA-II", "omopso_rl.algorithms.baselines:make_nsga2"),
    "nsga3": ("NSGA-III", "omopso_rl.algorithms.baselines:make_nsga3"),
    "moead": ("MOEA/D", "omopso_rl.algorithms.baselines:make_moead"),
    "smsemoa": ("SMS-EMOA", "omopso_rl.algorithms.baselines:make_smsemoa"),
    "pgmorl": ("PGMORL", "omopso_rl.algorithms.pgmorl:run", "run"),
}


# A factory's first two parameters (never options).
_POSITIONAL = ("pop_size", "n_obj")


def make_omopso(pop_size: int, n_obj: int, **options) -> Algorithm:
    """OMOPSO-RL with the paper's parameters unless ``options`` says otherwise."""
    from .omopso import OMOPSO

    check_options("omopso", OMOPSO.__init__, options, exclude=("self", "pop_size", "output"))
    return OMOPSO(pop_size=pop_size, **options)


def make_omopso_plus(pop_size: int, n_obj: int, **options) -> Algorithm:
    """OMOPSO-RL+ (``variant="plus"``): the paper's OMOPSO-RL with its additions switched on."""
    from .omopso import OMOPSO

    exclude = ("self", "pop_size", "variant", "output")
    check_options("omopso-plus", OMOPSO.__init__, options, exclude=exclude)
    return OMOPSO(pop_size=pop_size, variant="plus", **options)


def check_options(name: str, function: Callable, options: dict, exclude=()) -> dict:
    """``options`` if each is a named parameter of ``function`` with a value of its annotated
    type and range (:mod:`omopso_rl.algorithms.options`); else a one-line UserError."""
    from .options import check_options as check

    return check(name, function, options, exclude)


def _takes_any_keyword(function: Callable) -> bool:
    return any(p.kind == p.VAR_KEYWORD for p in inspect.signature(function).parameters.values())


def display_name(name: str) -> str:
    """The name used in tables and figures (e.g. ``NSGA-II``)."""
    return ALGORITHMS[name][0] if name in ALGORITHMS else name


def check_algorithm(name: str) -> None:
    if name not in ALGORITHMS:
        raise UserError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")


def kind(name: str) -> str:
    """``"population"`` (a pymoo Algorithm) or ``"run"`` (an adapter that trains on its own)."""
    check_algorithm(name)
    entry = ALGORITHMS[name]
    return entry[2] if len(entry) > 2 else "population"


def population_algorithms() -> list[str]:
    """The names of the pymoo Algorithms (those with equal evaluation budgets)."""
    return [name for name in ALGORITHMS if kind(name) == "population"]


def _factory(name: str) -> Callable:
    module, attribute = ALGORITHMS[name][1].split(":")
    return getattr(import_module(module), attribute)


def run_adapter(name: str) -> Callable:
    """The ``run(spec, progress)`` of an algorithm of kind ``"run"``."""
    if kind(name) != "run":
        raise UserError(f"algorithm {name!r} is a pymoo Algorithm, not a whole-run adapter")
    return _factory(name)


def check_settings(name: str, spec) -> None:
    """Raise a one-line UserError if algorithm ``name`` cannot run ``spec`` (a RunSpec)."""
    if kind(name) == "run":
        module = ALGORITHMS[name][1].split(":")[0]
        import_module(module).check(spec)
    else:
        from ..envs import describe

        n_obj = describe(spec.env_id)[2]
        make_algorithm(name, spec.pop_size, n_obj, dict(spec.algorithm_options))


def make_algorithm(name: str, pop_size: int, n_obj: int, options: dict | None = None) -> Algorithm:
    """A fresh pymoo Algorithm ``name`` with population ``pop_size`` for ``n_obj`` objectives."""
    if kind(name) != "population":
        raise UserError(f"algorithm {name!r} trains on its own; it is no pymoo Algorithm")
    factory = _factory(name)
    options = dict(options or {})
    if not _takes_any_keyword(factory):  # its keyword parameters are its options
        check_options(name, factory, options, exclude=_POSITIONAL)
    try:
        return factory(pop_size, n_obj, **options)
    except TypeError as error:
        raise UserError(f"bad option for algorithm {name!r}: {error}") from None
