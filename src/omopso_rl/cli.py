"""The ``omopso-rl`` command: one sub-command per module of :mod:`omopso_rl.commands`.

Each module says what its command is (``HELP``, ``DESCRIPTION``), adds its options
(``add_arguments(parser)``, where it has any) and runs it (``run(args)``).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from importlib import import_module

from . import __version__
from .core.errors import UserError

COMMANDS = (
    "run",
    "evaluate",
    "held_out",
    "study",
    "sensitivity",
    "report",
    "compare",
    "stats",
    "envs",
    "render",
)
# the module of each sub-command by the name typed on the command line
COMMAND_NAMES = {name.replace("_", "-"): name for name in COMMANDS}


# Each sub-command's one line in ``omopso-rl --help``, which lists them without importing their
# modules (and so without MuJoCo); tests/commands/test_syntax.py checks them against the modules.
SUMMARIES = {
    "run": "train a Pareto set of policies on one environment",
    "evaluate": "re-evaluate the saved policies of a run folder",
    "held_out": "re-evaluate the final set of existing run folders on held-out episodes",
    "study": "run a whole comparison study (resumable)",
    "sensitivity": "sensitivity analysis of an algorithm's hyper-parameters (resumable)",
    "report": "indicators, Table 1, ranks and tests, figures and index.html of a study",
    "compare": "studies of one budget that differ in their policy set-up, on one normalisation",
    "stats": "average ranks, Friedman, Nemenyi and rank-sum tests of a long-form table",
    "envs": "list the MO-Gymnasium environment ids",
    "render": "render policies of a run folder as videos",
}

# One example per sub-command, shown at the end of its --help.
EXAMPLES = {
    "run": "omopso-rl run --env mo-swimmer-v5 --generations 10 --bounds -2,2 "
    "--option inertia=0.3,0.3 --out runs/swimmer",
    "evaluate": "omopso-rl evaluate runs/swimmer --episodes 10 --seed 1 --out swimmer-eval.csv",
    "held_out": "omopso-rl held-out results/quick --held-out-episodes 10",
    "study": "omopso-rl study studies/quick.toml --out results/quick --generations 2 "
    "--pop-size 6 --bounds -2,2",
    "sensitivity": "omopso-rl sensitivity studies/sensitivity.toml --out results/sensitivity",
    "report": "omopso-rl report results/quick --out results/quick-report",
    "compare": "omopso-rl compare results/setup-full-paper results/setup-full-norm "
    "--out results/setups",
    "stats": "omopso-rl stats results/quick-report/table.csv --out summary.json",
    "envs": "omopso-rl envs",
    "render": "omopso-rl render runs/swimmer --out runs/swimmer-videos --policies extremes",
}

# A value that starts with a minus sign and a digit is a value, never an option: "-2,2",
# "-0.5", "-1e-3" (argparse's own rule takes only plain numbers such as "-2").
NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.,eE+\-]*$")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (the usage is in ``--help``), and which
    takes negative numbers and lists of them as values (``--bounds -2,2``)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(command: str | None = None, every: bool = False) -> argparse.ArgumentParser:
    """The ``omopso-rl`` parser with only ``command``'s options (``every``: all sub-commands').

    Each sub-command's module imports at its top what its handler runs (the report imports
    plotting, a study the job service), so a command line that names its sub-command loads
    that module alone; the others are then entered by name and one-line summary only, which is
    all that parsing that command line (and its errors, and ``omopso-rl --help``) shows of them.
    """
    parser = OneLineParser(
        prog="omopso-rl",
        description="Multi-objective RL by particle swarm (OMOPSO-RL, of the paper 'Particle "
        "Swarm Algorithm for Multi-objective Reinforcement Learning', whose settings are the "
        "defaults) and evolutionary search.",
    )
    parser.add_argument("--version", action="version", version=f"omopso-rl {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = COMMAND_NAMES.get(command or "")
    for name in COMMANDS:
        if not every and name != chosen:
            subparsers.add_parser(name.replace("_", "-"), help=SUMMARIES[name])
            continue
        try:
            module = import_module(f"omopso_rl.commands.{name}")
        except ModuleNotFoundError as error:
            if error.name == f"omopso_rl.commands.{name}":
                continue
            raise
        command_parser = subparsers.add_parser(
            name.replace("_", "-"),
            help=module.HELP,
            description=module.DESCRIPTION,
            epilog=f"example: {EXAMPLES[name]}",
        )
        if hasattr(module, "add_arguments"):  # a command with options (envs has none)
            module.add_arguments(command_parser)
        command_parser.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # the sub-command when it comes first (else, e.g. with --help, every one is built)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    # here, not at the top: the sub-commands' shared module imports the engines (MuJoCo), which
    # `omopso-rl --help` and `--version` never need
    from .commands.common import stop_on_sigterm

    try:
        # SIGTERM stops every command as Ctrl-C does: workers are ended, finished runs stay
        return int(stop_on_sigterm(lambda: args.handler(args)) or 0)
    except UserError as error:
        print(f"omopso-rl: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("omopso-rl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout is gone (| head): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except MemoryError:
        print(
            "omopso-rl: error: out of memory; use a smaller population, network or fewer "
            "episodes or workers",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
