"""Many runs: the job service that runs a set of specs (:mod:`.service`), the executors that
run them here or on Ray, reuse of finished runs, folder locks and progress."""

from __future__ import annotations

import warnings
from typing import Any


def __getattr__(name: str) -> Any:
    """``omopso_rl.jobs`` was the job service's module: its names are now :mod:`.service`'s."""
    from importlib import import_module

    service = import_module(f"{__name__}.service")
    try:
        value = getattr(service, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    warnings.warn(
        f"{__name__}.{name} is now {service.__name__}.{name}", DeprecationWarning, stacklevel=2
    )
    return value
