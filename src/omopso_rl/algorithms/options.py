"""Checking algorithm options against the signature that takes them: names, types, ranges.

The options of an algorithm (``--option KEY=VALUE``, a study's ``[algorithm_options.<name>]``)
are the keyword parameters of the function or class that takes them, and that signature is
their schema: a parameter's annotation gives the type a value must have, and
``typing.Annotated[float, Range(0, 1)]`` adds a range. So every algorithm, a new one included,
has its options checked one line each before anything runs, from its own signature:

- ``int``: an integer (not a boolean); ``float``: a finite number (never NaN or ±inf);
  ``bool``: true or false; ``str``: a string; ``Literal[...]``: one of its values;
- ``tuple[float, float]``: a list of exactly two; ``tuple[float, ...]`` / ``Sequence[float]``:
  a list of any length; unions (``float | None``): any of their members.

Range checks that depend on other settings (e.g. MOEA/D's neighbourhood and the population)
stay with the algorithm.
"""

from __future__ import annotations

import inspect
import math
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from ..core.errors import UserError


@dataclass(frozen=True)
class Range:
    """``low <= value <= high`` (``None``: unbounded on that side); for every number inside."""

    low: float | None = None
    high: float | None = None

    def holds(self, value: float) -> bool:
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def text(self) -> str:
        if self.low is not None and self.high is not None:
            return f"in [{self.low}, {self.high}]"
        return f">= {self.low}" if self.low is not None else f"<= {self.high}"


def _numbers(value) -> list:
    if isinstance(value, list | tuple):
        return [v for item in value for v in _numbers(item)]
    return [value] if isinstance(value, int | float) and not isinstance(value, bool) else []


def _plural(hint) -> str:
    names = {int: "integers", float: "numbers", bool: "booleans", str: "strings"}
    return names.get(hint) or f"values ({_describe(hint)})"


def _describe(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Annotated:
        ranges = [m.text() for m in args[1:] if isinstance(m, Range)]
        return _describe(args[0]) + (f" {' '.join(ranges)}" if ranges else "")
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args if a is not type(None)) or "null"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        if len(set(args)) == 1:
            return f"a list of {len(args)} {_plural(args[0])}"
        return f"a list of {len(args)} ({', '.join(_describe(a) for a in args)})"
    if origin in (list, Sequence):
        return f"a list of {_plural(args[0]) if args else 'values'}"
    return {
        int: "an integer",
        float: "a finite number",
        bool: "true or false",
        str: "a string",
        type(None): "null",
    }.get(hint, getattr(hint, "__name__", str(hint)))


def conforms(value, hint) -> bool:
    """Whether ``value`` (as parsed from JSON or TOML) has the type ``hint`` describes."""
    if hint is Any or hint is inspect.Parameter.empty:
        return True
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Annotated:
        ranges = [m for m in args[1:] if isinstance(m, Range)]
        return conforms(value, args[0]) and all(r.holds(v) for r in ranges for v in _numbers(value))
    if origin in (Union, types.UnionType):
        return any(conforms(value, a) for a in args)
    if origin is Literal:
        return any(value == a and type(value) is type(a) for a in args)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(conforms(v, args[0]) for v in value)
        return len(value) == len(args) and all(
            conforms(v, a) for v, a in zip(value, args, strict=True)
        )
    if origin in (list, Sequence) or hint in (list, tuple):
        if not isinstance(value, list | tuple):
            return False
        return not args or all(conforms(v, args[0]) for v in value)
    if hint is type(None) or hint is None:
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return (
            isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        )
    if hint is str:
        return isinstance(value, str)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # a hint this checker does not read: the algorithm checks it


def option_schema(function: Callable, exclude: Sequence[str] = ()) -> dict[str, Any]:
    """Option name -> type hint, for every named parameter of ``function`` not in ``exclude``."""
    try:
        hints = typing.get_type_hints(function, include_extras=True)
    except Exception:  # unresolvable annotations: names only
        hints = {}
    parameters = inspect.signature(function).parameters
    return {
        key: hints.get(key, Any)
        for key, p in parameters.items()
        if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and key not in exclude
    }


def check_options(
    name: str, function: Callable, options: dict, exclude: Sequence[str] = ()
) -> dict:
    """``options`` if every key is a named parameter of ``function`` with a value of its type.

    Anything else is a one-line UserError naming the option, the type or range it needs and
    the value given.
    """
    schema = option_schema(function, exclude)
    unknown = sorted(set(options) - set(schema))
    if unknown:
        raise UserError(
            f"unknown option {', '.join(map(repr, unknown))} for algorithm {name!r}; "
            f"known: {', '.join(sorted(schema)) or 'none'}"
        )
    for key, value in options.items():
        if not conforms(value, schema[key]):
            raise UserError(
                f"option {key!r} of algorithm {name!r} must be {_describe(schema[key])}, "
                f"got {value!r}"
            )
    return dict(options)
