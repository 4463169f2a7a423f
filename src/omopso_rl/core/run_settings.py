"""The settings of a run, each declared once: its type, default, range and help.

:class:`RunSettings` holds the settings that every job of a study shares (a study file's
``[run]`` table); :class:`RunDefinition` adds what differs from job to job (environment,
algorithm, seed, ...). Each field carries its :class:`Setting` in its metadata, and everything
else is derived from it: the defaults of :class:`~omopso_rl.run.runner.RunSpec` and its checks,
the ``run`` command's options (and the ``study`` command's overrides), the study file's
``[run]`` schema and defaults, a sensitivity file's run settings, the evaluation settings of a
run (:meth:`omopso_rl.evaluation.EvaluationSettings.of`) and the run's config.json
(:mod:`omopso_rl.run.config`). Adding a setting is one field here and its use where the run
needs it (docs/architecture.md).

A name that a registry owns (an engine, an activation, an algorithm) is checked by that
registry; here it is only a string.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .errors import UserError

# The largest magnitude of a weight bound: sums and differences of weights (velocities,
# mutation steps) stay finite far beyond it.
MAX_BOUND = 1e100
SEED_LIMIT = 2**63  # seeds lie in [0, 2**63)

# kind -> (the TOML types a study file may give, what the one-line error says it must be)
KINDS: dict[str, tuple[tuple[type, ...], str]] = {
    "int": ((int,), "an integer"),
    "number": ((int, float), "a number"),
    "name": ((str,), "a string"),
    "sizes": ((list,), "a list of layer sizes"),
    "bounds": ((list,), "a list [low, high]"),
}


@dataclass(frozen=True)
class Setting:
    """One setting of a run: how it is checked, its default and its help.

    ``help`` is the ``run`` option's text before its default; ``{choices}`` in it is the
    names of the registry that owns the value (filled in by the command). ``shown`` is the
    default as the help writes it (None: the default itself). ``optional``: None is a value
    too (``shown`` says what it means). ``table``: a key of a study's ``[run]`` table (else
    a job's own: its seed, its workers, ...). ``study_option``: kept for settings declared
    with it; every setting of a study's ``[run]`` table is a ``study`` option that overrides
    the file.
    """

    kind: str
    default: Any
    help: str = ""
    shown: str | None = None
    minimum: int | float | None = None
    maximum: int | float | None = None
    optional: bool = False
    metavar: str | None = None
    table: bool = True
    study_option: bool = False
    name: str = ""

    @property
    def option(self) -> str:
        """The command-line option, ``--pop-size`` for ``pop_size``."""
        return "--" + self.name.replace("_", "-")

    @property
    def schema(self) -> tuple[tuple[type, ...], str]:
        """(accepted TOML types, what to say) for the study file's schema."""
        return KINDS[self.kind]

    @property
    def default_text(self) -> str:
        """The default as the help writes it."""
        return str(self.default) if self.shown is None else self.shown

    def check(self, value: Any) -> Any:
        """``value`` normalised (a tuple for a list, a float for a number), or a one-line
        UserError naming the setting."""
        if value is None and self.optional:
            return None
        return _CHECKS[self.kind](self, value)

    def parse(self, text: str) -> Any:
        """The value written ``text`` on the command line, checked; UserError if not."""
        return self.check(_PARSERS[self.kind](self, text))


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _check_int(setting: Setting, value: Any) -> int:
    if not _is_int(value):
        raise UserError(f"{setting.name} must be an integer, got {value!r}")
    if setting.minimum is not None and value < setting.minimum:
        raise UserError(f"{setting.name} must be at least {setting.minimum}, got {value}")
    if setting.maximum is not None and value > setting.maximum:
        raise UserError(f"{setting.name} must be at most {setting.maximum}, got {value}")
    return int(value)


def _check_number(setting: Setting, value: Any) -> float:
    low = -math.inf if setting.minimum is None else setting.minimum
    high = math.inf if setting.maximum is None else setting.maximum
    if not _is_number(value) or not low <= value <= high:  # refuses NaN too
        raise UserError(f"{setting.name} must be a number in [{low:g}, {high:g}], got {value!r}")
    if not math.isfinite(value):  # config.json is strict JSON: every number finite
        raise UserError(f"{setting.name} must be a finite number, got {value!r}")
    return float(value)


def _check_name(setting: Setting, value: Any) -> str:
    if not isinstance(value, str):
        raise UserError(f"{setting.name} must be a string, got {value!r}")
    return value


def _check_sizes(setting: Setting, value: Any) -> tuple[int, ...]:
    """Positive integers; the empty list too (no hidden layer: a linear policy)."""
    if not isinstance(value, list | tuple) or not all(_is_int(v) and v >= 1 for v in value):
        raise UserError(
            f"{setting.name} must be a list of positive integers ([] for none), got "
            f"{list(value) if isinstance(value, tuple) else value!r}"
        )
    return tuple(int(v) for v in value)


def _check_bounds(setting: Setting, value: Any) -> tuple[float, float]:
    name = setting.name
    try:
        low, high = value
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a pair [low, high], got {value!r}") from None
    if not (_is_number(low) and _is_number(high)):
        raise UserError(f"{name} must be two numbers, got {value!r}")
    if not (np.isfinite(low) and np.isfinite(high)):
        raise UserError(f"{name} must be finite, got {list(value)!r}")
    if not low < high:
        raise UserError(f"{name} must satisfy low < high, got {list(value)!r}")
    if max(abs(low), abs(high)) > MAX_BOUND:
        raise UserError(
            f"{name} must lie within ±{MAX_BOUND:g} (the search's differences of weights "
            f"overflow beyond), got {list(value)!r}"
        )
    return float(low), float(high)


_CHECKS = {
    "int": _check_int,
    "number": _check_number,
    "name": _check_name,
    "sizes": _check_sizes,
    "bounds": _check_bounds,
}


def _items(text: str, what: str) -> list[str]:
    items = [item.strip() for item in text.split(",")]
    if not text.strip() or "" in items:
        raise UserError(f"expected comma-separated {what}, got {text!r}")
    return items


def _parse_int(setting: Setting, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise UserError(f"not an integer: {text!r}") from None


def _parse_number(setting: Setting, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UserError(f"not a number: {text!r}") from None


def _parse_sizes(setting: Setting, text: str) -> tuple[int, ...]:
    if not text.strip():  # "": no hidden layer
        return ()
    try:
        return tuple(int(v) for v in _items(text, "integers"))
    except ValueError:
        raise UserError(f"expected comma-separated integers, got {text!r}") from None


def _parse_bounds(setting: Setting, text: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"expected LOW,HIGH, got {text!r}") from None
    return low, high


_PARSERS = {
    "int": _parse_int,
    "number": _parse_number,
    "name": lambda setting, text: text,
    "sizes": _parse_sizes,
    "bounds": _parse_bounds,
}


def declare(kind: str, default: Any, help: str = "", **more: Any) -> Any:
    """A dataclass field that carries its :class:`Setting` (a job's own: keyword-only)."""
    setting = Setting(kind, default, help, **more)
    return field(default=default, kw_only=True, metadata={"setting": setting})


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """The settings a study's jobs share (its ``[run]`` table); the paper's are the defaults.

    The order of the fields is the order of study.json's identity (config.json's is
    :mod:`omopso_rl.run.config`'s).
    """

    pop_size: int = declare("int", 20, "swarm/population size", minimum=2)
    generations: int = declare(
        "int",
        100,
        "iterations after the initial population, the paper's g_max",
        minimum=0,
        study_option=True,
    )
    episodes: int = declare("int", 5, "episodes per evaluation", minimum=1, study_option=True)
    max_episode_steps: int | None = declare(
        "int",
        None,
        "cap every episode at N steps",
        shown="the environment's time limit",
        minimum=1,
        optional=True,
        study_option=True,
    )
    hidden: tuple[int, ...] = declare(
        "sizes",
        (4, 4, 4),
        'hidden layer sizes; empty ("" here, [] in a file): a linear policy',
        shown="4,4,4",
        metavar="N,N,...",
    )
    activation: str = declare("name", "tanh", "hidden activation: {choices}")
    bounds: tuple[float, float] = declare(
        "bounds", (-1.0, 1.0), "weight bounds, finite", shown="-1,1", metavar="LOW,HIGH"
    )
    gamma: float = declare(
        "number", 1.0, "discount factor of returns, in [0, 1]", minimum=0.0, maximum=1.0
    )
    # None: the default engine (a run records the engine it used)
    engine: str | None = declare(
        "name", "fast", "evaluation engine: {choices}", optional=True, study_option=True
    )
    held_out_episodes: int = declare(
        "int",
        10,
        "episodes of the held-out evaluation of the final set, on seeds no training "
        "episode used; 0: none",
        minimum=0,
        study_option=True,
    )
    # The policy set-up of ARS (docs/algorithm.md, "Policy set-ups"): the policy sees its
    # observations normalised by the run's running state statistics, and the training
    # returns lose a constant per step (the alive bonus). The defaults are the paper's.
    observation_filter: str = declare(
        "name",
        "none",
        "observation normalisation: {choices} (mean-std: (s - mean) / std of the run's "
        "states so far, updated once per generation)",
    )
    obs_std_floor: float = declare(
        "number",
        0.01,
        "least standard deviation of the observation filter (mean-std)",
        minimum=0.0,
    )
    alive_shift: float = declare(
        "number",
        0.0,
        "subtracted per step from each training return that carries the healthy reward "
        "(hopper, walker2d, ant, humanoid); held-out returns keep it",
        minimum=0.0,
    )

    def check(self) -> None:
        """Raise a one-line UserError for the first setting of the wrong type or out of range."""
        for name, setting in declared(type(self)).items():
            setting.check(getattr(self, name))

    def shared(self) -> dict[str, Any]:
        """The values of the :class:`RunSettings` fields (those a study's jobs share)."""
        return {name: getattr(self, name) for name in RUN_SETTINGS}

    @classmethod
    def from_table(cls, table: dict, where: str = "run") -> RunSettings:
        """The settings of a ``[run]``-like table, defaults for the keys it leaves out; a value
        out of range is a one-line UserError naming ``where.key``."""
        return RunSettings(**checked(table, where))


@dataclass(frozen=True)
class RunDefinition(RunSettings):
    """Everything that defines a run: the shared settings and the job's own."""

    env_id: str
    algorithm: str = "omopso"
    seed: int = declare(
        "int", 0, "fixes every result", minimum=0, maximum=SEED_LIMIT - 1, table=False
    )
    workers: int = declare("int", 1, minimum=1, table=False)
    algorithm_options: dict = field(default_factory=dict, kw_only=True)
    trial: int | None = declare("int", None, minimum=0, optional=True, table=False)
    # a paired study's trial seed (omopso_rl.run.paired_trials); None: unpaired
    trial_seed: int | None = declare(
        "int", None, minimum=0, maximum=SEED_LIMIT - 1, optional=True, table=False
    )


_DECLARED: dict[type, dict[str, Setting]] = {}


def declared(cls: type = RunDefinition) -> dict[str, Setting]:
    """name -> :class:`Setting` of every declared field of ``cls``, in declaration order."""
    if cls not in _DECLARED:
        _DECLARED[cls] = {
            f.name: _named(f.metadata["setting"], f.name)
            for f in fields(cls)
            if "setting" in f.metadata
        }
    return _DECLARED[cls]


def _named(setting: Setting, name: str) -> Setting:
    return setting if setting.name == name else Setting(**{**setting.__dict__, "name": name})


SETTINGS: dict[str, Setting] = declared(RunDefinition)
RUN_SETTINGS: dict[str, Setting] = {n: s for n, s in SETTINGS.items() if s.table}
DEFAULTS = RunSettings()
# The settings that config.json and study.json have always recorded. A setting declared
# after them is recorded only where it differs from its default: the folders written before
# it then still match a study (and resume), and a seed still gives the same bytes.
# config.json's setting entries of version 1, in their order (omopso_rl.run.config).
VERSION_1_SETTINGS = (
    "env_id",
    "algorithm",
    "pop_size",
    "generations",
    "episodes",
    "seed",
    "max_episode_steps",
    "hidden",
    "activation",
    "bounds",
    "gamma",
    "engine",
    "workers",
    "algorithm_options",
    "trial",
)
FIRST_SETTINGS = frozenset((*VERSION_1_SETTINGS, "held_out_episodes", "trial_seed"))
# The settings of the policies and their episodes: a run on a test problem has neither.
ENVIRONMENT_SETTINGS = (
    "episodes",
    "max_episode_steps",
    "hidden",
    "activation",
    "bounds",
    "gamma",
    "engine",
    "observation_filter",
    "obs_std_floor",
    "alive_shift",
)


def recorded(name: str, value: Any) -> bool:
    """Whether the setting ``name`` of this ``value`` is written to config.json and to a
    study's identity (any other key: always)."""
    return name not in SETTINGS or name in FIRST_SETTINGS or value != SETTINGS[name].default


def checked(table: dict, where: str) -> dict[str, Any]:
    """The run settings of ``table`` (keys of :data:`RUN_SETTINGS`) checked and normalised,
    defaults for those it leaves out."""
    values = {}
    for name, setting in RUN_SETTINGS.items():
        try:
            values[name] = setting.check(table[name]) if name in table else setting.default
        except UserError as error:
            raise UserError(f"{where}.{error}") from None
    return values


def check_bounds(bounds: Any) -> tuple[float, float]:
    """``bounds`` as two finite floats ``low < high`` within ``±MAX_BOUND``, or a one-line
    UserError."""
    return SETTINGS["bounds"].check(bounds)
