"""A job folder's identity file (e.g. ``study.json``): the settings that decide every result of
the folder, as a dict, with the path and SHA-256 of the file it was started from beside it.

:func:`open_folder` writes it into a new folder, or checks that a folder holds the same
identity (a folder started with another one is refused, never mixed; a count such as a study's
trials may grow); :func:`amend_identity` records a setting changed once the runs hold it.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from ..core.errors import UserError
from ..run.outputs import write_text_atomic
from ..run.runner import package_versions
from .locks import LOCK_FILE

FORMAT_VERSION = 1


def write_json(path: Path, data) -> None:
    """Write JSON atomically (a reader sees the old file or the new one); strict JSON."""
    write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def differences(mine: dict, theirs: dict) -> list[str]:
    """``key: mine here, theirs there`` for every key whose values differ."""
    keys = sorted(set(mine) | set(theirs))
    return [
        f"{k}: {mine.get(k)!r} here, {theirs.get(k)!r} there"
        for k in keys
        if mine.get(k) != theirs.get(k)
    ]


def stored_identity(out: Path, marker: str) -> dict | None:
    """The identity stored in ``out/marker``, or None when the folder has no such file."""
    path = Path(out) / marker
    if not path.exists():
        return None
    try:
        stored = json.loads(path.read_text())
        identity = stored["identity"]
    except (ValueError, KeyError, TypeError):
        raise UserError(f"{path} is corrupt; move it away or choose another --out") from None
    # a file without "format" predates it: the first format
    version = stored.get("format", FORMAT_VERSION)
    if type(version) is not int or version != FORMAT_VERSION:
        raise UnknownFormat(
            f"{path} has format {version!r}, which this omopso-rl does not read (it reads "
            f"format {FORMAT_VERSION}); use the omopso-rl that wrote it, or another --out"
        )
    return identity


class UnknownFormat(UserError):
    """A folder's identity file of a format this version does not read."""


def source_identity(source: str | None) -> dict:
    """The file a folder was started from: its path and the SHA-256 of its bytes (None when
    there is no such file, or it is empty)."""
    text = Path(source).read_bytes() if source and Path(source).is_file() else b""
    return {"source": source, "source_sha256": hashlib.sha256(text).hexdigest() if text else None}


def open_folder(
    out: Path,
    identity: dict,
    marker: str,
    kind: str = "study",
    *,
    source: str | None = None,
    growable: frozenset[str] = frozenset(),
) -> None:
    """Create ``out`` holding ``identity`` in ``marker``, or check that it holds that identity.

    A new folder stores the path and hash of the file it was started from, ``source``
    (:func:`source_identity`), beside the identity, for information (never for a match).
    A setting in ``growable`` (a count, such as a study's trials) may be larger than the stored
    one: the folder's identity then takes the new value, and what it holds stays valid.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    theirs = stored_identity(out, marker)
    if theirs is not None:
        found = differences(identity, theirs)
        grown = [
            k
            for k in growable
            if isinstance(identity.get(k), int)
            and isinstance(theirs.get(k), int)
            and identity[k] > theirs[k]
        ]
        if found and len(grown) == len(found):
            stored = json.loads((out / marker).read_text())
            stored["identity"] = identity
            stored.setdefault("grown", []).append(
                {k: [theirs[k], identity[k]] for k in grown}
                | {"at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
            )
            write_json(out / marker, stored)
        elif found:
            found = _explained(out, marker, kind, identity, theirs, grown)
            raise UserError(
                f"{out} holds a {kind} with other settings ({'; '.join(found)}); "
                "use another --out, or the folder's settings"
            )
        return
    if any(p.name != LOCK_FILE for p in out.iterdir()):
        raise UserError(f"{out} is not empty and holds no {marker}; choose another --out")
    write_json(
        out / marker,
        {
            "format": FORMAT_VERSION,
            "identity": identity,
            **source_identity(source),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "versions": package_versions(),
        },
    )


def _explained(
    out: Path, marker: str, kind: str, mine: dict, theirs: dict, grown: list[str]
) -> list[str]:
    """The differences that stop ``mine`` from opening ``out`` (a grown count is allowed and
    left out), each changed since the folder was started said with the command that did it."""
    try:
        amended = json.loads((Path(out) / marker).read_text()).get("amended", [])
    except (OSError, ValueError, AttributeError):
        amended = []
    by = {
        key: entry.get("by")
        for entry in amended
        if isinstance(entry, dict)
        for key in entry
        if key not in ("by", "at")
    }
    found = []
    for key in sorted(set(mine) | set(theirs)):
        if key in grown or mine.get(key) == theirs.get(key):
            continue
        text = f"{key}: {mine.get(key)!r} here, {theirs.get(key)!r} there"
        if key in by:
            text += f" (set by omopso-rl {by[key]} since the {kind} started)"
        found.append(text)
    return found


def amend_identity(out: Path, marker: str, values: dict, by: str) -> None:
    """Set ``values`` in the identity of ``out/marker`` once the folder's runs hold them (e.g.
    held-out returns over other episodes), the change listed under ``amended``."""
    stored = json.loads((Path(out) / marker).read_text())
    old = stored["identity"]
    changed = {k: [old.get(k), v] for k, v in values.items() if old.get(k) != v}
    if changed:
        old.update(values)
        at = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        stored.setdefault("amended", []).append(changed | {"by": by, "at": at})
        write_json(Path(out) / marker, stored)
