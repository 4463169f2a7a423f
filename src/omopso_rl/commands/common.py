"""Argument types and option groups shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from ..core.errors import UserError, deprecated
from ..core.machine import usable_cores
from ..core.run_settings import SETTINGS, Setting
from ..evaluation import DEFAULT_ENGINE, ENGINES
from ..run.render import parse_size

T = TypeVar("T")


def counted(count: int, noun: str) -> str:
    """``"1 episode"``, ``"2 episodes"``: a count and its noun, singular for one."""
    return f"{count} {noun if count == 1 else noun + 's'}"


def folder_path(text: str) -> str:
    """A folder given on the command line: an empty string is refused (it would mean ".")."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty string")
    return text


def positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def comma_items(text: str, what: str) -> list[str]:
    """The items of a comma-separated list, stripped; an empty item (``"4,,4"``, a leading or
    trailing comma) is refused rather than dropped."""
    items = [item.strip() for item in text.split(",")]
    if not text.strip() or "" in items:
        raise argparse.ArgumentTypeError(f"expected comma-separated {what}, got {text!r}")
    return items


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def open_unit_float(text: str) -> float:
    """A number strictly between 0 and 1 (e.g. a significance level)."""
    value = _float(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1), got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number above 0 (e.g. a frame rate)."""
    value = _float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def frame_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> ``(320, 240)`` (see :func:`omopso_rl.run.render.parse_size`)."""
    try:
        return parse_size(text)
    except UserError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _type_name(setting: Setting) -> str:
    """The kind of value an option takes, named as the other options' types are."""
    if setting.kind == "int":
        return "non_negative_int" if not setting.minimum else "positive_int"
    if setting.kind == "number":
        return "unit_float" if (setting.minimum, setting.maximum) == (0, 1) else "number"
    return {"sizes": "int_tuple", "bounds": "float_pair"}.get(setting.kind, setting.kind)


def setting_type(setting: Setting) -> Callable[[str], Any]:
    """The argparse type of a run setting: its value parsed and checked by its declaration."""

    def parse(text: str) -> Any:
        try:
            return setting.parse(text)
        except UserError as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    parse.__name__ = _type_name(setting)
    return parse


def add_setting_option(
    parser: argparse.ArgumentParser,
    setting: Setting,
    *,
    names: Iterable[str] | None = None,
    restrict: bool = False,
    study: bool = False,
) -> None:
    """The option of a declared run setting (:mod:`omopso_rl.core.run_settings`): ``names`` fills in
    the ``{choices}`` of its help (and, with ``restrict``, are its only values). ``study``:
    an override of a study file's value, None by default."""
    names = list(names or ())
    text = setting.help.format(choices=", ".join(names))
    default = "the file's, else " + setting.default_text if study else setting.default_text
    parser.add_argument(
        setting.option,
        type=str if setting.kind == "name" else setting_type(setting),
        choices=names if restrict else None,
        default=None if study else setting.default,
        metavar=setting.metavar,
        help=f"{text} (default: {default})",
    )


def _json_or_text(value: str) -> object:
    try:
        return json.loads(value)
    except (json.JSONDecodeError, RecursionError):
        return value


def key_value(text: str) -> tuple[str, object]:
    """``"epsilon=0.01"`` -> ``("epsilon", 0.01)``; values parsed as JSON where they can be, and
    a comma-separated value as a list of them, as in every other option: ``inertia=0.3,0.3``
    is ``inertia=[0.3,0.3]``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    parsed = _json_or_text(value)
    if isinstance(parsed, str) and "," in value:
        return key.strip(), [_json_or_text(item.strip()) for item in comma_items(value, "values")]
    return key.strip(), parsed


class _DeprecatedAlias(argparse.Action):
    """An old option name: stores into the new one's destination, with one deprecation line."""

    def __init__(self, *args, new: str, **kwargs) -> None:
        self.new = new
        super().__init__(*args, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        deprecated(option_string or self.option_strings[0], self.new)
        setattr(namespace, self.dest, values)


def add_deprecated_alias(
    parser: argparse.ArgumentParser, old: str, new: str, dest: str, type: Callable[[str], Any]
) -> None:
    """``old``, the former name of option ``new``: it still works (hidden from ``--help``),
    saying once on stderr which name to use."""
    parser.add_argument(
        old,
        dest=dest,
        type=type,
        action=_DeprecatedAlias,
        new=new,
        default=argparse.SUPPRESS,
        help=argparse.SUPPRESS,
    )


def add_first_trials_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--trials N`` (``args.first_trials``): only trials 0 .. N-1 of ``what``."""
    parser.add_argument(
        "--trials",
        dest="first_trials",
        type=positive_int,
        default=None,
        metavar="N",
        help=f"only the first N trials of {what} (trials 0 .. N-1): an interim report of a "
        "study still running, whose first trials are whole (default: every trial)",
    )


def add_workers_option(parser: argparse.ArgumentParser) -> None:
    """``--workers``: evaluation threads (None: all cores)."""
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="evaluation threads; results do not depend on it; more than the cores are "
        f"capped (default: all cores, {usable_cores()} here)",
    )


def add_engine_options(parser: argparse.ArgumentParser, max_steps_default=None) -> None:
    """``--engine``, ``--workers`` and ``--max-episode-steps`` (for replaying a run's
    policies: a run's own options are :func:`add_setting_option`'s)."""
    parser.add_argument(
        "--engine",
        choices=sorted(ENGINES),
        default=None,
        help=f"evaluation engine: {', '.join(sorted(ENGINES))} (default: {DEFAULT_ENGINE})",
    )
    add_workers_option(parser)
    parser.add_argument(
        "--max-episode-steps",
        type=setting_type(SETTINGS["max_episode_steps"]),
        default=max_steps_default,
        help="cap every episode at N steps (default: the run's own cap, else the "
        "environment's time limit)",
    )


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def stop_on_sigterm(work: Callable[[], T]) -> T:
    """``work()`` with SIGTERM stopping it as Ctrl-C does: workers are terminated, finished runs
    stay."""
    if threading.current_thread() is not threading.main_thread():
        return work()  # signal handlers belong to the main thread
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        return work()
    finally:
        signal.signal(signal.SIGTERM, previous)


def report_failures(failures: list, details: Path) -> int:
    """Each failed job in one line on stderr and how to retry them; the exit status (1 if any)."""
    if not failures:
        return 0
    for job, failure in failures:
        print(f"failed: {job.label}: {failure.error}", file=sys.stderr)
    print(
        f"{len(failures)} job(s) failed (details in {details}); "
        "run the same command again to retry them",
        file=sys.stderr,
    )
    return 1
