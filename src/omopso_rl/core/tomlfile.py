"""Reading and checking a TOML settings file (a study file, a sensitivity file).

Every mistake is one :class:`~omopso_rl.core.errors.UserError` line naming the file: a file that is
missing, unreadable or not UTF-8, invalid TOML, an unknown section or key, a value of the wrong
type. A file's own schema (its sections, their keys and types) stays with the module that owns
the file; this module only applies it.
"""

from __future__ import annotations

import sys
from collections.abc import Collection
from pathlib import Path

from .errors import UserError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

# A table's schema: key -> (accepted types, what to say of them), e.g. ((int,), "an integer").
Schema = dict[str, tuple[tuple[type, ...], str]]


def read_text(path: str | Path, what: str) -> str:
    """The text of the file ``path`` (a ``what``, e.g. "study file"), or a one-line UserError:
    missing, unreadable, not UTF-8."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"no such {what}: {path}")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise UserError(f"cannot read {path}: {error.strerror or error}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UserError(
            f"{path} is not UTF-8 text (byte {error.start}); save it as UTF-8"
        ) from None


def check_type(where: str, value, kinds: tuple[type, ...], what: str) -> None:
    """A one-line UserError unless ``value`` is of one of ``kinds`` (a bool is no number)."""
    if kinds == (bool,):
        if not isinstance(value, bool):
            raise UserError(f"{where} must be {what}, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, kinds):
        raise UserError(f"{where} must be {what}, got {value!r}")


def check_table(source: str, section: str, table, schema: Schema) -> None:
    """One line for a ``[section]`` that is not a table, an unknown key or a value of a wrong
    type; ``schema`` maps each key to (accepted types, what to say)."""
    if not isinstance(table, dict):
        raise UserError(f"{source}: [{section}] must be a table")
    for key, value in table.items():
        if key not in schema:
            raise UserError(f"{source}: unknown key {section}.{key} (known: {', '.join(schema)})")
        kinds, what = schema[key]
        check_type(f"{source}: {section}.{key}", value, kinds, what)


def check_names(source: str, key: str, values) -> tuple[str, ...]:
    """``key``'s list of names (environments, algorithms): non-empty, strings, none twice."""
    if not values or not all(isinstance(v, str) for v in values):
        raise UserError(f"{source}: {key} must be a non-empty list of strings")
    if len(set(values)) != len(values):
        raise UserError(f"{source}: {key} lists a name twice")
    return tuple(values)


def load_toml(text: str, source: str, sections: Collection[str]) -> dict:
    """The tables of a TOML file, refusing invalid TOML and unknown sections in one line."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise UserError(f"{source} is not valid TOML: {error}") from None
    for section in data:
        if section not in sections:
            raise UserError(f"{source}: unknown section [{section}] (known: {', '.join(sections)})")
    return data
