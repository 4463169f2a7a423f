"""The one exception type for user mistakes: the CLI prints it as a single line; and the one
line that says an old name still works."""

from __future__ import annotations

import sys


class UserError(Exception):
    """Bad input from the user (unknown id, option out of range, corrupt file...)."""


def deprecated(old: str, new: str, where: str = "") -> None:
    """The one line on stderr that says an old name still works and names the new one."""
    prefix = f"{where}: " if where else ""
    print(f"omopso-rl: deprecated: {prefix}{old} is now {new}", file=sys.stderr)


def renamed_key(table: dict, old: str, new: str, source: str, where: str) -> dict:
    """``table`` with its old key ``old`` read as ``new`` (one deprecation line); both given is
    a mistake."""
    if old not in table:
        return table
    if new in table:
        place = f"{where} gives" if where else "the file gives"
        raise UserError(f"{source}: {place} both {old!r} and {new!r}; {old!r} is the old name")
    if where:
        deprecated(f"{where}.{old}", f"{where}.{new}", source)
    else:  # a section of the file
        deprecated(f"[{old}]", f"[{new}]", source)
    return {(new if key == old else key): value for key, value in table.items()}
