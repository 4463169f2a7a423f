"""Algorithms by name: the CLI, the study runner and the tests all iterate over this table."""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from importlib.metadata import entry_points
from typing import Any, cast

from pymoo.core.algorithm import Algorithm

from ..core.envs import describe
from ..core.errors import UserError
from .adapter import Adapter
from .names import display_name
from .omopso.algorithm import OMOPSO
from .options import check_options as _check_options


@dataclass(frozen=True)
class Entry:
    """One algorithm: a pymoo Algorithm built by a factory, or a foreign adapter.

    ``factory`` names ``factory(pop_size, n_obj, **options) -> pymoo Algorithm`` as
    ``"module:factory"`` (an algorithm outside the table: its name, resolved by
    :func:`resolve_factory`); the run layer steps that Algorithm generation by generation.
    ``adapter`` names the module of an algorithm that trains on its own
    (:class:`~omopso_rl.algorithms.adapter.Adapter`: ``check(spec)`` and
    ``train(spec, context) -> SearchResult``). Exactly one of the two is given.
    """

    name: str  # the name of --algorithm, studies and run folders
    display: str = ""  # the name in tables and figures (left out: :mod:`.names`' or the name)
    factory: str | None = None
    adapter: str | None = None

    def __post_init__(self) -> None:
        if not self.display:
            object.__setattr__(self, "display", display_name(self.name))
        if (self.factory is None) == (self.adapter is None):
            raise ValueError(f"algorithm {self.name!r}: give exactly one of factory and adapter")

    @property
    def folder(self) -> str:
        """The name as one folder name (:func:`folder_name`)."""
        return folder_name(self.name)

    @property
    def trains_on_its_own(self) -> bool:
        """Whether a foreign adapter runs the whole search (no equal evaluation budget)."""
        return self.adapter is not None

    def load_adapter(self) -> Adapter:
        """The adapter's module; a UserError for a pymoo Algorithm."""
        if self.adapter is None:
            raise UserError(
                f"algorithm {self.name!r} is a pymoo Algorithm, not a whole-run adapter"
            )
        return cast(Adapter, import_module(self.adapter))

    def build(self, pop_size: int, n_obj: int, options: dict | None = None) -> Algorithm:
        """A fresh pymoo Algorithm with population ``pop_size`` for ``n_obj`` objectives."""
        if self.factory is None:
            raise UserError(f"algorithm {self.name!r} trains on its own; it is no pymoo Algorithm")
        factory = resolve_factory(self.factory)
        options = dict(options or {})
        if not _takes_any_keyword(factory):  # its keyword parameters are its options
            check_options(self.name, factory, options, exclude=_POSITIONAL)
        try:
            algorithm = factory(pop_size, n_obj, **options)
        except UserError:
            raise
        except TypeError as error:
            raise UserError(f"bad option for algorithm {self.name!r}: {error}") from None
        except Exception as error:  # the factory's own failure (a researcher's code)
            raise UserError(
                f"algorithm {self.name!r}: its factory failed: {exception_line(error)}"
            ) from None
        if not isinstance(algorithm, Algorithm):
            raise UserError(
                f"algorithm {self.name!r}: its factory returned {type(algorithm).__name__}, "
                "not a pymoo Algorithm"
            )
        return algorithm

    def check(self, spec: Any) -> None:
        """Raise a one-line UserError if this algorithm cannot run ``spec`` (a RunSpec on an
        environment): an adapter checks it, a pymoo Algorithm is built for it."""
        if self.adapter is not None:
            self.load_adapter().check(spec)
        else:
            self.build(spec.pop_size, describe(spec.env_id)[2], dict(spec.algorithm_options))


# The order is the order of tables and figures (new entries go last, so that existing figures
# keep their colours).
ALGORITHMS: dict[str, Entry] = {
    entry.name: entry
    for entry in (
        Entry("omopso", factory="omopso_rl.algorithms.registry:make_omopso"),
        Entry("omopso-plus", factory="omopso_rl.algorithms.registry:make_omopso_plus"),
        Entry("nsga2", factory="omopso_rl.algorithms.baselines:make_nsga2"),
        Entry("nsga3", factory="omopso_rl.algorithms.baselines:make_nsga3"),
        Entry("moead", factory="omopso_rl.algorithms.baselines:make_moead"),
        Entry("smsemoa", factory="omopso_rl.algorithms.baselines:make_smsemoa"),
        Entry("pgmorl", adapter="omopso_rl.algorithms.pgmorl"),
        Entry("mopso-cd", factory="omopso_rl.algorithms.swarms:make_mopso_cd"),
        Entry("cmopso", factory="omopso_rl.algorithms.swarms:make_cmopso"),
        Entry("spea2", factory="omopso_rl.algorithms.baselines:make_spea2"),
        Entry("agemoea2", factory="omopso_rl.algorithms.baselines:make_agemoea2"),
        Entry("como-cmaes", factory="omopso_rl.algorithms.cmaes:make_como_cmaes"),
        Entry("cmaes-ws", factory="omopso_rl.algorithms.cmaes:make_cmaes_ws"),
        Entry("omopso-bb", factory="omopso_rl.algorithms.registry:make_omopso_bb"),
        Entry("omopso-h", factory="omopso_rl.algorithms.registry:make_omopso_h"),
    )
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
    check_options("omopso", OMOPSO.__init__, options, exclude=("self", "pop_size", "output"))
    return OMOPSO(pop_size=pop_size, **options)


def make_omopso_plus(pop_size: int, n_obj: int, **options) -> Algorithm:
    """OMOPSO-RL+ (``variant="plus"``): the paper's OMOPSO-RL with its additions switched on."""
    exclude = ("self", "pop_size", "variant", "output")
    check_options("omopso-plus", OMOPSO.__init__, options, exclude=exclude)
    return OMOPSO(pop_size=pop_size, variant="plus", **options)


def make_omopso_bb(pop_size: int, n_obj: int, **options) -> Algorithm:
    """OMOPSO-BB (``variant="bare-bones"``): the paper's OMOPSO-RL with bare-bones moves,
    elitist survival and SMPSO's mutation (docs/algorithm.md)."""
    exclude = ("self", "pop_size", "variant", "output")
    check_options("omopso-bb", OMOPSO.__init__, options, exclude=exclude)
    return OMOPSO(pop_size=pop_size, variant="bare-bones", **options)


def make_omopso_h(pop_size: int, n_obj: int, **options) -> Algorithm:
    """OMOPSO-H (``variant="hybrid"``): OMOPSO-BB's elitist bare-bones swarm on nine slots in
    ten, a generational SMPSO swarm on the tenth, an unbounded ε-archive (docs/algorithm.md)."""
    exclude = ("self", "pop_size", "variant", "output")
    check_options("omopso-h", OMOPSO.__init__, options, exclude=exclude)
    return OMOPSO(pop_size=pop_size, variant="hybrid", **options)


def check_options(name: str, function: Callable, options: dict, exclude=()) -> dict:
    """``options`` if each is a named parameter of ``function`` with a value of its annotated
    type and range (:mod:`omopso_rl.algorithms.options`); else a one-line UserError."""
    return _check_options(name, function, options, exclude)


def exception_line(error: BaseException) -> str:
    """``"Type: message"`` of ``error`` in one line (the first line of its message)."""
    lines = str(error).strip().splitlines()
    return f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__


def _import_failure(name: str, module: str, error: ImportError) -> str:
    """Why importing ``module`` failed: the module itself is missing, or one that it imports."""
    missing = getattr(error, "name", None)
    if isinstance(error, ModuleNotFoundError) and missing is not None:
        if missing == module or module.startswith(f"{missing}."):
            return f"algorithm {name!r}: no module {missing!r}"
        return (
            f"algorithm {name!r}: module {module!r} fails to import: it imports {missing!r}, "
            "which is not installed"
        )
    return f"algorithm {name!r}: module {module!r} fails to import ({exception_line(error)})"


def _takes_any_keyword(function: Callable) -> bool:
    return any(p.kind == p.VAR_KEYWORD for p in inspect.signature(function).parameters.values())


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
                f"algorithm {name!r} ({point.value}) cannot be loaded: {exception_line(error)}"
            ) from None
    else:
        module, _, attribute = name.partition(":")
        if not module or not attribute:
            raise UserError(f"algorithm {name!r}: a factory is named as package.module:function")
        try:
            imported = import_module(module)
        except ImportError as error:
            raise UserError(_import_failure(name, module, error)) from None
        except Exception as error:  # a module that fails while it is imported
            raise UserError(
                f"algorithm {name!r}: module {module!r} fails to import ({exception_line(error)})"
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


def lookup(name: str) -> Entry:
    """The entry of algorithm ``name``: a registered one, or one outside the table (a factory
    path or an installed package's name, shown by its name); a one-line UserError if none."""
    check_algorithm(name)
    return ALGORITHMS[name] if name in ALGORITHMS else Entry(name, name, factory=name)


def kind(name: str) -> str:
    """``"population"`` (a pymoo Algorithm) or ``"run"`` (an adapter that trains on its own),
    for callers that name it; :attr:`Entry.trains_on_its_own` says the same."""
    return "run" if lookup(name).trains_on_its_own else "population"


def population_algorithms() -> list[str]:
    """The names of the pymoo Algorithms (those with equal evaluation budgets)."""
    return [name for name, entry in ALGORITHMS.items() if not entry.trains_on_its_own]


def check_settings(name: str, spec) -> None:
    """Raise a one-line UserError if algorithm ``name`` cannot run ``spec`` (a RunSpec)."""
    lookup(name).check(spec)


def make_algorithm(name: str, pop_size: int, n_obj: int, options: dict | None = None) -> Algorithm:
    """A fresh pymoo Algorithm ``name`` with population ``pop_size`` for ``n_obj`` objectives."""
    return lookup(name).build(pop_size, n_obj, options)
