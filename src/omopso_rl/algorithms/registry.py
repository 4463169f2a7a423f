"""Algorithms by name: the CLI, the study runner and the tests all iterate over this table."""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from importlib import import_module
from importlib.metadata import entry_points

from pymoo.core.algorithm import Algorithm

from ..errors import UserError

# name -> (display name, "module:factory"[, kind]). The kind is "population" when left out:
# the factory takes (pop_size, n_obj, **options) and returns a pymoo Algorithm that the
# runner steps generation by generation. Kind "run": an adapter of an algorithm that trains
# on its own; "module:run" takes (RunSpec, progress) and returns a RunRecord, and the module
# has ``check(RunSpec)``, which refuses what it cannot run before a study starts. The order
# is the order of tables and figures (new entries go last, so that existing figures keep their
# colours).
ALGORITHMS: dict[str, tuple[str, ...]] = {
    "omopso": ("OMOPSO-RL", "omopso_rl.algorithms.registry:make_omopso"),
    "omopso-plus": ("OMOPSO-RL+", "omopso_rl.algorithms.registry:make_omopso_plus"),
    "nsga2": ("NSGA-II", "omopso_rl.algorithms.baselines:make_nsga2"),
    "nsga3": ("NSGA-III", "omopso_rl.algorithms.baselines:make_nsga3"),
    "moead": ("MOEA/D", "omopso_rl.algorithms.baselines:make_moead"),
    "smsemoa": ("SMS-EMOA", "omopso_rl.algorithms.baselines:make_smsemoa"),
    "pgmorl": ("PGMORL", "omopso_rl.algorithms.pgmorl:run", "run"),
    "mopso-cd": ("MOPSO-CD", "omopso_rl.algorithms.swarms:make_mopso_cd"),
    "cmopso": ("CMOPSO", "omopso_rl.algorithms.swarms:make_cmopso"),
    "spea2": ("SPEA2", "omopso_rl.algorithms.baselines:make_spea2"),
    "agemoea2": ("AGE-MOEA-II", "omopso_rl.algorithms.baselines:make_agemoea2"),
    "como-cmaes": ("COMO-CMA-ES", "omopso_rl.algorithms.cmaes:make_como_cmaes"),
    "cmaes-ws": ("CMA-ES-WS", "omopso_rl.algorithms.cmaes:make_cmaes_ws"),
}

# Algorithms outside this table (docs/extending.md): ``package.module:factory``, resolved by
# import, or a name that an installed package declares in this entry-point group, e.g.
# ``[project.entry-points."omopso_rl.algorithms"] myalgo = "mypackage.mymodule:make"``. Their
# factory is called as ``factory(pop_size, n_obj, **options)`` and returns a pymoo Algorithm;
# their display name is the name itself.
ENTRY_POINT_GROUP = "omopso_rl.algorithms"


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
    """The name used in tables and figures (e.g. ``NSGA-II``); any other name as it is."""
    return ALGORITHMS[name][0] if name in ALGORITHMS else name


def folder_name(name: str) -> str:
    """``name`` as one folder name: a registered name as it is, and in a factory path
    (``package.module:factory``) every character other than letters, digits, ``.``, ``_`` and
    ``-`` replaced by ``_`` (``:`` is no file-name character everywhere)."""
    return name if name in ALGORITHMS else re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _installed() -> dict:
    """name -> entry point of the algorithms that installed packages declare."""
    return {point.name: point for point in entry_points(group=ENTRY_POINT_GROUP)}


def resolve_factory(name: str) -> Callable:
    """The factory of an algorithm outside :data:`ALGORITHMS`, or a one-line UserError."""
    if ":" not in name:
        point = _installed().get(name)
        if point is None:
            raise UserError(
                f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}, "
                "or name a factory as package.module:function"
            )
        try:
            factory = point.load()
        except Exception as error:  # an installed package that does not import
            raise UserError(
                f"algorithm {name!r} ({point.value}) cannot be loaded: {error}"
            ) from None
    else:
        module, _, attribute = name.partition(":")
        if not module or not attribute:
            raise UserError(f"algorithm {name!r}: a factory is named as package.module:function")
        try:
            imported = import_module(module)
        except ImportError as error:
            raise UserError(f"algorithm {name!r}: no module {module!r} ({error})") from None
        except Exception as error:  # a module that fails while it is imported
            message = f"{type(error).__name__}: {error}".splitlines()[0]
            raise UserError(
                f"algorithm {name!r}: module {module!r} fails to import ({message})"
            ) from None
        factory = imported
        for part in attribute.split("."):
            factory = getattr(factory, part, None)
        if factory is None:
            raise UserError(f"algorithm {name!r}: module {module!r} has no {attribute!r}")
    if not callable(factory):
        raise UserError(f"algorithm {name!r}: {factory!r} is not callable")
    return factory


def check_algorithm(name: str) -> None:
    """Raise a one-line UserError unless ``name`` names an algorithm that can be built."""
    if not isinstance(name, str):
        raise UserError(f"an algorithm is named by a string, got {name!r}")
    if name not in ALGORITHMS:
        resolve_factory(name)


def kind(name: str) -> str:
    """``"population"`` (a pymoo Algorithm) or ``"run"`` (an adapter that trains on its own)."""
    check_algorithm(name)
    if name not in ALGORITHMS:
        return "population"
    entry = ALGORITHMS[name]
    return entry[2] if len(entry) > 2 else "population"


def population_algorithms() -> list[str]:
    """The names of the pymoo Algorithms (those with equal evaluation budgets)."""
    return [name for name in ALGORITHMS if kind(name) == "population"]


def _factory(name: str) -> Callable:
    if name not in ALGORITHMS:
        return resolve_factory(name)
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
        algorithm = factory(pop_size, n_obj, **options)
    except TypeError as error:
        raise UserError(f"bad option for algorithm {name!r}: {error}") from None
    if not isinstance(algorithm, Algorithm):
        raise UserError(
            f"algorithm {name!r}: its factory returned {type(algorithm).__name__}, not a pymoo "
            "Algorithm"
        )
    return algorithm
