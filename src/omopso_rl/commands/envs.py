"""``omopso-rl envs``: the environment ids that ``--env`` and ``--envs`` accept."""

from __future__ import annotations

import argparse

import gymnasium as gym

from ..core.envs import OBJECTIVE_NAMES, PAPER_ENVIRONMENTS, install_hint, missing_packages

HELP = "list the MO-Gymnasium environment ids"
DESCRIPTION = (
    "Print every registered MO-Gymnasium environment id, one per line; the "
    "paper's seven MuJoCo environments are marked with *, and those whose optional "
    "packages are not installed here with the command that installs them."
)


def environment_ids() -> list[str]:
    """The ids registered by MO-Gymnasium, sorted."""

    ids = {
        env_id
        for env_id, spec in gym.registry.items()
        if str(spec.entry_point).startswith("mo_gymnasium")
    }
    return sorted(ids | set(OBJECTIVE_NAMES))


def run(args: argparse.Namespace) -> int:
    for env_id in environment_ids():
        missing, extra = missing_packages(env_id)
        if missing:
            assert extra is not None  # a missing module is one of OPTIONAL_PACKAGES, with its extra
            print(f"{env_id} (not installed: {install_hint(extra)})")
        else:
            print(f"{env_id} *" if env_id in PAPER_ENVIRONMENTS else env_id)
    return 0
