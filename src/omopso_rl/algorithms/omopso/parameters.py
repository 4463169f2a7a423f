"""OMOPSO's settings, declared once: each with its default (the paper's), its check and its help.

:class:`OMOPSOParameters` is the declaration. Everything else is derived from it: the keyword
options of ``OMOPSO(...)`` (:func:`takes_options` writes them into the constructor's signature,
which the registry checks options against), their conversion and checks
(:meth:`OMOPSOParameters.for_variant`), the variants' defaults (:data:`VARIANT_DEFAULTS`) and
OMOPSO-RL+'s preset (the additions of :data:`PLUS_ADDITIONS` it keeps, :data:`PLUS_KEPT`).
A new setting is one field here and the component that reads it (docs/algorithm.md).
"""

from __future__ import annotations

import inspect
import math
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, cast

import numpy as np

from ...core.dominance import CROWDING_MEASURES
from ...core.errors import UserError
from ...core.run_settings import DEFAULTS
from .archive_updates import EPSILON_RULES
from .local_search import LOCAL_SEARCHES
from .operators import BOUNDARY_RULES

INERTIA_RULES = ("schedule", "uniform")
MUTATIONS = ("polynomial", "thirds")
MOVES = ("velocity", "bare-bones", "hybrid")
LEADER_SOURCES = ("leaders", "archive", "slots", "gated")
HYBRID_CHOICES = ("particle", "weight", "slots")
SURVIVALS = ("generational", "elitist")
PERSONAL_BEST_RULES = ("non-dominated", "dominance")

# Keywords that go on to pymoo's Algorithm.
ALGORITHM_KEYWORDS = frozenset(
    {
        "termination",
        "display",
        "callback",
        "archive",
        "return_least_infeasible",
        "save_history",
        "verbose",
        "seed",
        "evaluator",
    }
)

Coefficient = float | tuple[float, float]

# OMOPSO-RL+'s additions to the paper's variant, each a set of parameters that can be switched
# on alone (the ablation of docs/algorithm.md measures each one).
PLUS_ADDITIONS: dict[str, dict[str, Any]] = {
    # SMPSO's velocity rules (coefficients in [1.5, 2.5], constriction, |v| <= half the range),
    # the coefficients' range falling to the paper's c1 = c2 = 1.5 over the run.
    "velocity": {
        "c1": (1.5, 2.5),
        "c2": (1.5, 2.5),
        "constriction": True,
        "velocity_limit": 0.5,
        "acceleration_end": 1.5,
    },
    # SMPSO's mutation: probability 1/n_var, index 20, on a sixth of the swarm.
    "mutation": {"mutation_probability": None, "distribution_index": 20.0, "mutated_share": 1 / 6},
    # Truncation and leader tournament by the special crowding distance (weights and returns).
    "crowding": {"crowding": "decision-objective"},
    # (1+1)-style Gaussian steps around archive members, a fifth of each generation's budget.
    "local_search": {"local_search": "gaussian", "local_search_share": 0.2},
    # Re-evaluation of archive members, a tenth of each generation's budget.
    "reevaluation": {"reevaluation_share": 0.1},
    # An unbounded ε-archive, as jMetal's (its ε-grid still bounds it).
    "archive": {"archive_capacity": math.inf},
}
# The additions OMOPSO-RL+ keeps (the measurements behind the choice: docs/algorithm.md).
PLUS_KEPT = ("velocity", "mutation", "local_search", "archive")

# The defaults of each variant; any parameter not listed keeps the dataclass default (the paper's).
VARIANT_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {},
    "classic": {
        "inertia": (0.1, 0.5),
        "inertia_rule": "uniform",
        "c1": (1.5, 2.0),
        "c2": (1.5, 2.0),
        "mutation": "thirds",
        "mutation_probability": None,
        "epsilon": 0.0075,
        "archive_capacity": math.inf,
        "leaders_capacity": 100,
    },
    "plus": {key: value for name in PLUS_KEPT for key, value in PLUS_ADDITIONS[name].items()},
    # OMOPSO-BB (docs/algorithm.md, "The swarm at full length"): bare-bones moves around the
    # personal best and the leader, elitist survival of the swarm, a personal best replaced only
    # by a position that dominates it, SMPSO's light mutation.
    "bare-bones": {
        "move": "bare-bones",
        "survival": "elitist",
        "personal_best_rule": "dominance",
        **PLUS_ADDITIONS["mutation"],
    },
    # OMOPSO-H (docs/algorithm.md, "OMOPSO-H"): OMOPSO-BB on nine slots in ten, and on the
    # tenth a generational SMPSO swarm (OMOPSO-RL+'s velocity rule, every move kept), sharing
    # the leaders and an unbounded ε-archive.
    "hybrid": {
        "move": "hybrid",
        "hybrid_choice": "slots",
        "survival": "elitist",
        "elitist_share": 0.9,
        "personal_best_rule": "dominance",
        **PLUS_ADDITIONS["velocity"],
        **PLUS_ADDITIONS["mutation"],
        **PLUS_ADDITIONS["archive"],
    },
}
# The variants: one entry of VARIANT_DEFAULTS each (a variant is checked against that table).
VARIANTS = tuple(VARIANT_DEFAULTS)


# A check takes a setting's name and value and returns what is wrong with it, or None.
Check = Callable[[str, Any], str | None]


def _rule(fails: Callable[[Any], bool], phrase: str, show=str, optional: bool = False) -> Check:
    """``"<name> <phrase>, got <value>"`` where ``fails(value)``; ``None`` passes if optional."""

    def check(name: str, value: Any) -> str | None:
        if optional and value is None:
            return None
        return f"{name} {phrase}, got {show(value)}" if fails(value) else None

    return check


def _one_of(choices: Sequence[str] | dict[str, Any], label: str | None = None) -> Check:
    def check(name: str, value: Any) -> str | None:
        if value in choices:
            return None
        return f"unknown {label or name} {value!r}; choose from: {', '.join(choices)}"

    return check


def _bad_coefficient(value) -> bool:
    low, high = (value, value) if np.isscalar(value) else tuple(value)
    return not 0 <= low <= high


# The check of c1, c2 and acceleration_end: a constant or a range, never negative.
_COEFFICIENT_RULE = _rule(
    _bad_coefficient, "must be >= 0 or a pair 0 <= low <= high", repr, optional=True
)


def _check_epsilon(name: str, value: Any) -> str | None:
    if isinstance(value, str):
        return None if value == "auto" else f"epsilon must be a number or 'auto', got {value!r}"
    if np.any(np.asarray(value, dtype=float) < 0):
        return f"epsilon must be >= 0, got {value!r}"
    return None


def _floats(value) -> tuple[float, ...]:
    return tuple(float(v) for v in value)


def _as_coefficient(value: float | Sequence[float]) -> float | tuple[float, ...]:
    """A float, or a tuple of floats (a pair once the checks have passed)."""
    # np.isscalar's stub narrows to numpy's scalar types, never to a float: hence the casts
    if np.isscalar(value):
        return float(cast(float, value))
    return _floats(cast(Sequence[float], value))


def _as_epsilon(value):
    """A sequence as a tuple of floats; a number, ``"auto"`` or an array as it is."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        return _floats(value)
    return value


def _setting(default: Any, help: str, check: Check | None = None, convert=None) -> Any:
    """One setting: its default, its help, its check and how a given value is converted."""
    return field(default=default, metadata={"help": help, "check": check, "convert": convert})


_variant = _one_of(VARIANT_DEFAULTS, "OMOPSO variant")


@dataclass(frozen=True)
class OMOPSOParameters:
    """The settings of one OMOPSO configuration; the defaults are the paper's variant.

    Each field's help (``fields(OMOPSOParameters)[i].metadata["help"]``) says what it does;
    the table of docs/algorithm.md gives every variant's value. Build one with
    :meth:`for_variant`, which takes a variant's defaults and checks the result.
    """

    variant: str = _setting(
        "paper", "a name of VARIANT_DEFAULTS (paper, classic, plus, bare-bones, hybrid)", _variant
    )
    pop_size: int = _setting(
        20,
        "evaluations per generation (the swarm, unless local steps or re-evaluations take some)",
        _rule(
            lambda v: not (isinstance(v, int | np.integer) and v >= 1),
            "must be a positive integer",
            repr,
        ),
    )
    inertia: tuple[float, float] = _setting(
        (0.5, 0.1),
        "schedule: (start, end) of a linear fall over the run; uniform: (low, high) of a draw "
        "per particle and generation",
        _rule(lambda v: len(v) != 2 or min(v) < 0, "must be a pair of numbers >= 0", repr),
        _floats,
    )
    inertia_rule: str = _setting("schedule", "schedule or uniform", _one_of(INERTIA_RULES))
    c1: Coefficient = _setting(
        1.5,
        "cognitive coefficient: a constant, or (low, high) drawn per particle and generation",
        _COEFFICIENT_RULE,
        _as_coefficient,
    )
    c2: Coefficient = _setting(
        1.5,
        "social coefficient: a constant, or (low, high) drawn per particle and generation",
        _COEFFICIENT_RULE,
        _as_coefficient,
    )
    acceleration_end: Coefficient | None = _setting(
        None,
        "None: c1, c2 as given all run; else both move linearly to this constant or range",
        _COEFFICIENT_RULE,
        _as_coefficient,
    )
    acceleration_span: float = _setting(
        1.0,
        "the share of the run over which c1, c2 move to acceleration_end",
        _rule(lambda v: not 0 < v <= 1, "must lie in (0, 1]"),
    )
    random_per_dimension: bool = _setting(
        False, "r1, r2 one per particle (Algorithm 1) or one per particle and variable"
    )
    move: str = _setting(
        "velocity",
        "velocity (x + v, Algorithm 1), bare-bones (a draw N((pBest + L) / 2, |pBest - L|) "
        "per weight, Kennedy's bare-bones swarm) or hybrid (either, by bare_bones_share)",
        _one_of(MOVES),
    )
    bare_bones_share: float = _setting(
        0.5,
        "hybrid (choice particle or weight): the chance that a particle or a weight takes the "
        "bare-bones draw; the others take the velocity rule",
        _rule(lambda v: not 0 <= v <= 1, "must lie in [0, 1]"),
    )
    hybrid_choice: str = _setting(
        "particle",
        "hybrid: the bare-bones-or-velocity choice drawn per particle, per weight, or by slot "
        "(slots: the elitist slots, the first elitist_share of the swarm, take bare-bones "
        "draws, the others the velocity rule)",
        _one_of(HYBRID_CHOICES, "hybrid choice"),
    )
    leader_source: str = _setting(
        "leaders",
        "where each particle's leader is drawn from by binary tournament on crowding: leaders "
        "(the non-dominated particles cut to leaders_capacity) or archive (the ε-archive); "
        "slots or gated: the elitist slots from the first front of their own particles "
        "(slots), or that front with the leaders that dominate one of its members in place of "
        "those members (gated), the other slots from the leaders",
        _one_of(LEADER_SOURCES, "leader source"),
    )
    survival: str = _setting(
        "generational",
        "generational (every particle moves to its new position, Algorithm 1) or elitist (the "
        "next swarm is the best swarm-size of the old swarm and the moved particles, by "
        "non-dominated rank, then crowding distance)",
        _one_of(SURVIVALS),
    )
    elitist_share: float = _setting(
        1.0,
        "elitist: the share of the swarm's slots (the first ones) whose next particles are the "
        "best of their old and moved particles; every other slot takes its moved particle "
        "whatever it is worth (1: the whole swarm is elitist)",
        _rule(lambda v: not 0 < v <= 1, "must lie in (0, 1]"),
    )
    elitist_share_end: float | None = _setting(
        None,
        "None: elitist_share all run; else the share moves linearly from elitist_share to this "
        "value over the first elitist_share_span of the run (1: the velocity slots only early)",
        _rule(lambda v: not 0 < v <= 1, "must lie in (0, 1]", optional=True),
    )
    elitist_share_span: float = _setting(
        1.0,
        "the share of the run over which elitist_share moves to elitist_share_end",
        _rule(lambda v: not 0 < v <= 1, "must lie in (0, 1]"),
    )
    personal_best_rule: str = _setting(
        "non-dominated",
        "a particle's pBest moves to its new position unless the pBest dominates it "
        "(non-dominated, the paper's) or only when the new position dominates it (dominance)",
        _one_of(PERSONAL_BEST_RULES, "personal-best rule"),
    )
    mutation: str = _setting(
        "polynomial",
        "polynomial (on mutated_share of the swarm) or thirds (jMetal's non-uniform / uniform / "
        "none)",
        _one_of(MUTATIONS),
    )
    mutation_probability: float | None = _setting(
        0.1,
        "per variable; None: 1 / n_var",
        _rule(lambda v: not 0 <= v <= 1, "must lie in [0, 1]", optional=True),
    )
    distribution_index: float = _setting(
        15.0, "polynomial mutation's index η", _rule(lambda v: v < 0, "must be >= 0")
    )
    mutated_share: float = _setting(
        1.0,
        "the share of the swarm mutated each generation, evenly spread over the particles",
        _rule(lambda v: not 0 <= v <= 1, "must lie in [0, 1]"),
    )
    perturbation: float = _setting(
        0.5,
        "uniform mutation's width and non-uniform mutation's b",
        _rule(lambda v: v <= 0, "must be positive"),
    )
    epsilon: float | tuple[float, ...] | str = _setting(
        "auto",
        "the ε-archive's ε: a number, one per objective, or auto (epsilon_fraction × the range "
        "of each objective over the archive and the solutions offered to it)",
        _check_epsilon,
        _as_epsilon,
    )
    epsilon_fraction: float = _setting(
        0.0075, "the fraction of epsilon auto", _rule(lambda v: not 0 <= v, "must be >= 0")
    )
    epsilon_rule: str = _setting(
        "box", "box (ε-grid) or additive ε-dominance", _one_of(EPSILON_RULES)
    )
    archive_capacity: float = _setting(
        100,
        "ε-archive size limit (math.inf: unbounded)",
        _rule(lambda v: not v >= 1, "must be at least 1", optional=True),
    )
    leaders_capacity: float | None = _setting(
        None,
        "leaders size limit (None: the swarm size)",
        _rule(lambda v: not v >= 1, "must be at least 1", optional=True),
    )
    boundary: str = _setting(
        "reverse",
        "velocity at a bound: reverse (×−1) or zero",
        _one_of(BOUNDARY_RULES, "boundary rule"),
    )
    crowding: str = _setting(
        "objective",
        "objective (NSGA-II's) or decision-objective (the special crowding distance), for "
        "truncation and the leader tournament",
        _one_of(tuple(CROWDING_MEASURES)),
    )
    velocity_limit: float | None = _setting(
        None,
        "|v| at most this fraction of the bounds' range (None: no limit)",
        _rule(lambda v: not v > 0, "must be positive", optional=True),
    )
    constriction: bool = _setting(False, "SMPSO's constriction factor χ on the velocity")
    local_search: str = _setting(
        "none",
        "none, gaussian or es (module omopso_rl.algorithms.omopso.local_search)",
        _one_of(LOCAL_SEARCHES),
    )
    local_search_share: float = _setting(
        0.0,
        "the share of each generation's evaluations given to local steps",
        _rule(lambda v: not 0 <= v < 1, "must lie in [0, 1)"),
    )
    local_search_sigma: float = _setting(
        0.05,
        "initial step (gaussian) or noise (es), as a fraction of the bounds' range",
        _rule(lambda v: not 0 < v <= 0.5, "must lie in (0, 0.5]"),
    )
    reevaluation_share: float = _setting(
        0.0,
        "the share of each generation's evaluations that re-evaluates archive members (their "
        "returns become the mean of every evaluation they had)",
        _rule(lambda v: not 0 <= v < 1, "must lie in [0, 1)"),
    )
    initial_scale: tuple[float, float] = _setting(
        (1.0, 1.0),
        "(smallest, largest) share of the bounds the initial positions span around the centre, "
        "spread geometrically over the initial generation; (1, 1): uniform over the whole box",
        _rule(
            lambda v: len(v) != 2 or not 0 < v[0] <= v[1] <= 1,
            "must be a pair 0 < smallest <= largest <= 1",
            repr,
        ),
        _floats,
    )

    @classmethod
    def for_variant(
        cls, variant: str = "paper", pop_size: int = DEFAULTS.pop_size, **overrides: Any
    ) -> OMOPSOParameters:
        """The parameters of ``variant``, with the non-``None`` ``overrides`` applied."""
        complaint = _variant("variant", variant)
        if complaint:
            raise UserError(complaint)
        converters = {f.name: f.metadata["convert"] for f in fields(cls)}
        chosen = {
            key: value if converters[key] is None else converters[key](value)
            for key, value in overrides.items()
            if value is not None
        }
        defaults = VARIANT_DEFAULTS[variant]
        parameters = cls(variant=variant, pop_size=pop_size, **{**defaults, **chosen})
        parameters.check()
        return parameters

    @property
    def local_search_evaluations(self) -> int:
        """Evaluations per generation given to local steps."""
        return 0 if self.local_search == "none" else round(self.local_search_share * self.pop_size)

    @property
    def reevaluations(self) -> int:
        """Evaluations per generation given to re-evaluating archive members."""
        return round(self.reevaluation_share * self.pop_size)

    @property
    def swarm_size(self) -> int:
        """Particles moved per generation: ``pop_size`` less the local and re-evaluations."""
        return self.pop_size - self.local_search_evaluations - self.reevaluations

    def check(self) -> None:
        """Raise ``UserError`` for a value out of range (each field's check, then the pairs)."""
        for f in fields(self):
            check = f.metadata["check"]
            complaint = check(f.name, getattr(self, f.name)) if check else None
            if complaint:
                raise UserError(complaint)
        if self.inertia_rule == "uniform" and self.inertia[0] > self.inertia[1]:
            raise UserError(f"a uniform inertia is a range (low, high), got {self.inertia!r}")
        if self.swarm_size < 1:
            raise UserError(
                f"local search and re-evaluation leave no particle of a swarm of {self.pop_size}"
            )


# The keyword options of OMOPSO(...): every setting but the two positional ones.
OPTIONS = tuple(f.name for f in fields(OMOPSOParameters) if f.name not in ("variant", "pop_size"))


def takes_options(init: Callable) -> Callable:
    """``init`` (``OMOPSO.__init__(self, pop_size, variant, *, output, **options)``) with every
    option of :data:`OPTIONS` in its signature: keyword-only, ``None`` (the variant's value) by
    default, typed as its field or ``None``. The registry checks options against it."""
    hints = typing.get_type_hints(OMOPSOParameters)
    signature = inspect.signature(init)
    given = list(signature.parameters.values())
    at = next(i for i, p in enumerate(given) if p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD))
    options = [
        inspect.Parameter(
            name, inspect.Parameter.KEYWORD_ONLY, default=None, annotation=hints[name] | None
        )
        for name in OPTIONS
    ]
    exposed = cast(Any, init)
    exposed.__signature__ = signature.replace(parameters=[*given[:at], *options, *given[at:]])
    exposed.__annotations__ = {
        **{p.name: p.annotation for p in options},
        **typing.get_type_hints(init),
    }
    return init
