"""The files of a run folder one at a time (format: docs/run-folder.md): their names and
columns, how their values are written, history.csv written live as a run goes, and the
readers that check each file as it is read (:func:`omopso_rl.run.folder.load_run` reads them
together).
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from pathlib import Path

import numpy as np

HISTORY_COLUMNS = (
    "generation",
    "evaluations",
    "episodes",
    "steps",
    "diverged",
    "wall_time_s",
    "front_size",
)
HELD_OUT_FILE = "held_out.csv"  # present when config.json has a "held_out" entry
# the same episodes' discounted returns: present when that entry has a "discount"
DISCOUNTED_FILE = "held_out_discounted.csv"


def write_csv(path: Path, header: list[str], rows) -> None:
    """Write the CSV file ``path``: its header, then its rows."""
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def format_values(values) -> list[str]:
    """Real numbers as the folder's files write them: each float's shortest round trip."""
    return [repr(float(v)) for v in values]


def config_file_text(config: dict) -> str:
    """The text of config.json."""
    # Strict JSON: a non-finite number in a config is a bug, never written as -Infinity.
    return json.dumps(config, indent=2, allow_nan=False) + "\n"


def write_held_out_csv(stream, names: list[str], returns: np.ndarray) -> None:
    """Write held_out.csv (or held_out_discounted.csv) into ``stream``."""
    writer = csv.writer(stream)
    writer.writerow(names)
    writer.writerows(format_values(row) for row in returns)


def history_row(values) -> list:
    """One row of history.csv from its values in :data:`HISTORY_COLUMNS` order."""
    g, e, p, s, d, t, k = values
    return [int(g), int(e), int(p), int(s), int(d), repr(float(t)), int(k)]


class LiveHistory:
    """history.csv written as a run goes: the header at once, then each generation's row
    appended and flushed when the generation ends (a long run can be followed with
    ``tail -f``). Its final bytes are those of the run folder's history.csv. Call it with a
    progress row (:data:`omopso_rl.algorithms.adapter.Progress`); ``close()`` at the end."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle = open(self.path, "w", newline="")
        self._writer = csv.writer(self._handle)
        self._writer.writerow(HISTORY_COLUMNS)
        self._handle.flush()

    def __call__(self, row: dict) -> None:
        self._writer.writerow(history_row([row[name] for name in HISTORY_COLUMNS]))
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()


def read_text(path: Path) -> str:
    """The text of one of the folder's files: UTF-8 without a byte-order mark."""
    data = path.read_bytes()
    if data.startswith(b"\xef\xbb\xbf"):
        raise ValueError(f"{path.name} starts with a byte-order mark; save it as UTF-8 without one")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(
            f"{path.name} is not UTF-8 text (byte {error.start} is {data[error.start]:#04x})"
        ) from None


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and body of one of the folder's CSV files; every value a finite real number."""
    rows = list(csv.reader(io.StringIO(read_text(path), newline="")))
    if not rows:
        raise ValueError(f"{path.name} is empty")
    header, body = rows[0], rows[1:]
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise ValueError(
                f"{path.name} line {line} has {len(row)} values where the header names "
                f"{len(header)}"
            )
    try:
        data = np.array([[float(v) for v in row] for row in body], dtype=np.float64)
    except ValueError as error:
        raise ValueError(f"{path.name}: {error}") from None
    data = data.reshape(len(body), len(header))
    bad = np.argwhere(~np.isfinite(data))
    if len(bad):
        line, column = bad[0]
        raise ValueError(
            f"{path.name} line {line + 2} holds {body[line][column].strip()!r} "
            f"({header[column]}): every value must be a finite number"
        )
    return header, data


def check_header(name: str, header: list[str], expected: list[str]) -> None:
    """Refuse a CSV header other than ``expected``, naming the file and both headers."""
    if list(header) != list(expected):
        raise ValueError(
            f"{name} has the columns {','.join(header)!r}, expected {','.join(expected)!r}"
        )


def is_npz(path: Path) -> bool:
    """Whether ``path`` is a zip archive, as numpy's ``.npz`` files are: anything else
    ``np.load`` would take for a pickle (it is never unpickled)."""
    with open(path, "rb") as handle:
        start = handle.read(4)
    return start == b"PK\x03\x04" and zipfile.is_zipfile(path)


def check_integers(values: np.ndarray) -> None:
    """Refuse counts (generations, evaluations...) that are not whole numbers."""
    if not np.all((values == np.round(values)) & (np.abs(values) < 2.0**53)):
        raise ValueError("a generation or count in history.csv or history_fronts.csv is no integer")


def strict_constant(name: str):
    """Refuse a non-finite constant (``NaN``, ``Infinity``) of config.json."""
    raise ValueError(f"config.json holds {name}: every number must be finite (strict JSON)")


def check_weights(weights: np.ndarray) -> None:
    """Refuse weights that are not a matrix of finite real numbers."""
    if weights.ndim != 2:
        raise ValueError(f"policies.npz: weights has {weights.ndim} dimensions, not 2")
    if weights.dtype.kind not in "fiu":
        raise ValueError(f"policies.npz: weights are {weights.dtype}, not real numbers")
    if not np.all(np.isfinite(weights)):
        row = int(np.argwhere(~np.isfinite(weights))[0][0])
        raise ValueError(
            f"policies.npz: the weights of policy {row} are not all finite (NaN or infinite)"
        )


def read_held_out(
    path: Path, config: dict, names: list[str], front: np.ndarray, name: str = HELD_OUT_FILE
):
    """held_out.csv (or held_out_discounted.csv) where config.json describes it (a file
    without that entry is a leftover)."""
    entry = config.get("held_out")
    if entry is None or (name == DISCOUNTED_FILE and "discount" not in entry):
        return None
    if name == DISCOUNTED_FILE:
        gamma = entry["discount"]
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 < gamma <= 1:
            raise ValueError(f"config.json: held_out.discount must lie in (0, 1], got {gamma!r}")
    if not (path / name).is_file():
        raise ValueError(f"config.json describes held-out returns but {name} is missing")
    header, held_out = read_csv(path / name)
    check_header(name, header, names)
    if held_out.shape != front.shape:
        raise ValueError(
            f"{name} does not match front.csv: {len(held_out)} policies where "
            f"front.csv has {len(front)}"
        )
    return held_out
