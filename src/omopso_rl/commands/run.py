"""``omopso-rl run``: one algorithm on one environment, written as a run folder."""

from __future__ import annotations

import argparse
import sys

from .common import (
    add_engine_options,
    float_pair,
    int_tuple,
    key_value,
    non_negative_int,
    positive_int,
    unit_float,
)


def add_parser(subparsers) -> None:
    from ..algorithms.registry import ALGORITHMS
    from ..policies import ACTIVATIONS

    parser = subparsers.add_parser(
        "run",
        help="train a Pareto set of policies on one environment",
        description="Run one algorithm on one MO-Gymnasium environment (the paper's settings "
        "are the defaults) and write a run folder (see docs/run-folder.md).",
    )
    parser.add_argument(
        "--env",
        default="mo-swimmer-v5",
        help="MO-Gymnasium environment id (default: %(default)s; omopso-rl envs lists them)",
    )
    parser.add_argument(
        "--algorithm",
        default="omopso",
        help=f"one of {', '.join(ALGORITHMS)} (default: %(default)s), or a factory "
        "package.module:function (docs/extending.md)",
    )
    parser.add_argument(
        "--pop-size",
        type=positive_int,
        default=20,
        help="swarm/population size (default: %(default)s)",
    )
    parser.add_argument(
        "--generations",
        type=non_negative_int,
        default=100,
        help="iterations after the initial population, the paper's g_max (default: %(default)s)",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=5,
        help="episodes per evaluation (default: %(default)s)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="fixes every result (default: %(default)s)"
    )
    parser.add_argument(
        "--hidden",
        type=int_tuple,
        default=(4, 4, 4),
        metavar="N,N,...",
        help="hidden layer sizes (default: 4,4,4)",
    )
    parser.add_argument(
        "--activation",
        default="tanh",
        help=f"hidden activation: {', '.join(ACTIVATIONS)} (default: %(default)s)",
    )
    parser.add_argument(
        "--bounds",
        type=float_pair,
        default=(-1.0, 1.0),
        metavar="LOW,HIGH",
        help="weight bounds, finite (default: -1,1)",
    )
    parser.add_argument(
        "--gamma",
        type=unit_float,
        default=1.0,
        help="discount factor of returns, in [0, 1] (default: %(default)s)",
    )
    parser.add_argument(
        "--option",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="algorithm option, e.g. --option epsilon=0.01 (repeatable; docs/algorithm.md and "
        "docs/study.md list them; default: none)",
    )
    parser.add_argument(
        "--held-out-episodes",
        type=non_negative_int,
        default=10,
        help="episodes of the held-out evaluation of the final set, on seeds no training "
        "episode used (0: none; default 10)",
    )
    add_engine_options(parser)
    parser.add_argument("--out", required=True, help="run folder to write (required)")
    parser.add_argument(
        "--force", action="store_true", help="replace an existing run folder (only a run folder)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..outputs import RUN_FOLDER, check_output
    from ..progress import RunProgress
    from ..resources import cap_workers
    from ..runfolder import write_run
    from ..runner import RunSpec
    from ..runner import run as run_spec

    out = check_output(args.out, RUN_FOLDER, args.force)
    workers, note = cap_workers(args.workers, "--workers")
    spec = RunSpec(
        env_id=args.env,
        algorithm=args.algorithm,
        pop_size=args.pop_size,
        generations=args.generations,
        episodes=args.episodes,
        seed=args.seed,
        max_episode_steps=args.max_episode_steps,
        hidden=tuple(args.hidden),
        activation=args.activation,
        bounds=tuple(args.bounds),
        gamma=args.gamma,
        engine=args.engine,
        workers=workers,
        algorithm_options=dict(args.option),
        held_out_episodes=args.held_out_episodes,
    )
    spec.check_settings()
    if note:
        print(f"omopso-rl: note: {note}", file=sys.stderr)
    progress = None if args.quiet else RunProgress(spec.generations + 1)
    try:
        record = run_spec(spec, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    write_run(out, record, force=args.force)
    for warning in record.config.get("warnings", []):
        print(f"omopso-rl: warning: {warning}", file=sys.stderr)
    last = {k: int(v[-1]) for k, v in record.history.items() if k != "wall_time_s"}
    print(
        f"wrote {out}: {len(record.front)} policies on the front, "
        f"{last['evaluations']} evaluations, {last['episodes']} episodes, {last['steps']} steps, "
        f"{record.history['wall_time_s'][-1]:.1f} s"
    )
    held_out = record.config.get("held_out")
    if held_out:
        print(
            f"held-out returns of the front: {held_out['episodes']} episodes per policy, "
            f"{held_out['steps']} steps (not part of the budget), in {out / 'held_out.csv'}"
        )
    return 0
