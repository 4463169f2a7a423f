"""``omopso-rl evaluate``: re-evaluate a run folder's saved policies on fresh episodes."""

from __future__ import annotations

import argparse
import csv
import io
import sys

import numpy as np

from ..core.envs import check_env_id, describe
from ..core.errors import UserError
from ..core.machine import cap_workers
from ..core.memory import check_memory
from ..core.policies import PolicySpec
from ..evaluation import evaluate
from ..run.folder import load_run, require_policies
from ..run.held_out import check_objectives
from ..run.outputs import EVALUATION_CSV, check_output, write_text_atomic
from ..run.runner import RunSpec
from .common import add_engine_options, folder_path, non_negative_int, positive_int

HELP = "re-evaluate the saved policies of a run folder"
DESCRIPTION = (
    "Reload the policies of RUN_DIR and print their mean returns over fresh "
    "seeded episodes (same episode cap and discount as the run unless overridden)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "run_dir", type=folder_path, metavar="RUN_DIR", help="a folder written by omopso-rl run"
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=5,
        help="episodes per policy (default: %(default)s)",
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="seed of the episodes (default: %(default)s)",
    )
    add_engine_options(parser)
    parser.add_argument(
        "--out", help="also write the mean returns to this CSV file (default: none)"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out file (only a table this command wrote)",
    )


def table(header: list[str], rows: list[list[str]]) -> str:
    """Right-aligned columns, each as wide as its widest cell, two spaces apart."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    return "\n".join(
        "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in [header, *rows]
    )


def run(args: argparse.Namespace) -> int:

    if args.seed >= 2**63:
        raise UserError(f"--seed must lie in [0, 2**63), got {args.seed}")
    out = check_output(args.out, EVALUATION_CSV, args.force) if args.out is not None else None
    record = load_run(args.run_dir)
    policy = require_policies(record, "evaluate")
    check_env_id(record.env_id)
    check_objectives(record)
    observation_space, action_space, _ = describe(record.env_id)
    expected = PolicySpec.from_spaces(
        observation_space, action_space, policy.hidden, policy.activation
    )
    try:
        policy.check_fits(expected, record.env_id)
    except UserError as error:
        raise UserError(f"{args.run_dir}: {error}") from None
    workers, note = cap_workers(args.workers, "--workers")
    check_memory(
        RunSpec(
            env_id=record.env_id,
            pop_size=max(2, len(record.weights)),
            generations=0,
            episodes=args.episodes,
            hidden=policy.hidden,
            activation=policy.activation,
        )
    )
    if note:
        print(f"omopso-rl: note: {note}", file=sys.stderr)
    # the run's episode cap, discount and policy architecture (head, normalisation) included
    settings = record.evaluation_settings(
        args.episodes, args.engine, workers, args.max_episode_steps
    )
    returns = evaluate(settings, record.weights, args.seed).mean_returns
    header = ["policy", *record.objective_names]
    print(table(header, [[str(i), *(f"{v:.3f}" for v in row)] for i, row in enumerate(returns)]))
    if out is not None:
        stream = io.StringIO(newline="")
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows([i, *map(repr, map(float, row))] for i, row in enumerate(returns))
        write_text_atomic(out, stream.getvalue())
        print(f"wrote {out}")
    if not np.all(np.isfinite(returns)):
        raise UserError("some policies returned non-finite returns")
    return 0
