"""Algorithms by name: the CLI, the study runner and the tests all iterate over this table."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from importlib import import_module

from pymoo.core.algorithm import Algorithm

from ..errors import UserError

# name -> (display name, "module:factory"); a factory takes (pop_size, n_obj, **options).
# The order is the order of tables and figures.
ALGORITHMS: dict[str, tuple[str, str]] = {
    "omopso": ("OMOPSO-RL", "omopso_rl.algorithms.registry:make_omopso"),
    "omopso-plus": ("OMOPSO-RL+", "omopso_rl.algorithms.registry:make_omopso_plus"),
    "nsga2": ("NSGA-II", "omopso_rl.algorithms.baselines:make_nsga2"),
    "nsga3": ("NSGA-III", "omopso_rl.algorithms.baselines:make_nsga3"),
    "moead": ("MOEA/D", "omopso_rl.algorithms.baselines:make_moead"),
    "smsemoa": ("SMS-EMOA", "omopso_rl.algorithms.baselines:make_smsemoa"),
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


def _factory(name: str) -> Callable[..., Algorithm]:
    module, attribute = ALGORITHMS[name][1].split(":")
    return getattr(import_module(module), attribute)


def make_algorithm(name: str, pop_size: int, n_obj: int, options: dict | None = None) -> Algorithm:
    """A fresh pymoo Algorithm ``name`` with population ``pop_size`` for ``n_obj`` objectives."""
    check_algorithm(name)
    factory = _factory(name)
    options = dict(options or {})
    if not _takes_any_keyword(factory):  # its keyword parameters are its options
        check_options(name, factory, options, exclude=_POSITIONAL)
    try:
        return factory(pop_size, n_obj, **options)
    except TypeError as error:
        raise UserError(f"bad option for algorithm {name!r}: {error}") from None
