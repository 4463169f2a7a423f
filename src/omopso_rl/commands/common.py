"""Argument types and option groups shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from ..errors import UserError
from ..evaluation import DEFAULT_ENGINE, ENGINES
from ..render import parse_size
from ..resources import usable_cores

T = TypeVar("T")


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


def int_tuple(text: str) -> tuple[int, ...]:
    """``"4,4,4"`` -> ``(4, 4, 4)``."""
    items = comma_items(text, "integers")
    try:
        values = tuple(int(v) for v in items)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected positive layer sizes, got {text!r}")
    return values


def float_pair(text: str) -> tuple[float, float]:
    """``"-1,1"`` -> ``(-1.0, 1.0)``; both finite."""
    try:
        low, high = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW,HIGH, got {text!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise argparse.ArgumentTypeError(f"expected finite LOW,HIGH, got {text!r}")
    if not low < high:
        raise argparse.ArgumentTypeError(f"expected LOW < HIGH, got {text!r}")
    return low, high


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def unit_float(text: str) -> float:
    value = _float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text!r}")
    return value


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
    """``"320x240"`` -> ``(320, 240)`` (see :func:`omopso_rl.render.parse_size`)."""
    try:
        return parse_size(text)
    except UserError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def key_value(text: str) -> tuple[str, object]:
    """``"epsilon=0.01"`` -> ``("epsilon", 0.01)``; values parsed as JSON where they can be."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), json.loads(value)
    except (json.JSONDecodeError, RecursionError):
        return key.strip(), value


def add_engine_options(parser: argparse.ArgumentParser, max_steps_default=None) -> None:
    """``--engine``, ``--workers`` and ``--max-episode-steps``."""
    parser.add_argument(
        "--engine",
        choices=sorted(ENGINES),
        default=None,
        help=f"evaluation engine: {', '.join(sorted(ENGINES))} (default: {DEFAULT_ENGINE})",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="evaluation threads; results do not depend on it; more than the cores are "
        f"capped (default: all cores, {usable_cores()} here)",
    )
    parser.add_argument(
        "--max-episode-steps",
        type=positive_int,
        default=max_steps_default,
        help="cap every episode at N steps (default: the environment's time limit)",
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
