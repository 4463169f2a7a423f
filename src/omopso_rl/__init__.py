"""omopso-rl: multi-objective reinforcement learning by particle swarm and evolutionary search.

OMOPSO-RL is the algorithm of "Particle Swarm Algorithm for Multi-objective Reinforcement
Learning" (docs/algorithm.md): OMOPSO whose particles are the weights of policy networks. The
public names, in the order a researcher meets them:

- train: :func:`train` (one run, with an optional per-generation callback), :class:`RunSpec`
  (its settings), :func:`run_study` (a study file), :func:`write_report` (its report);
- use what was trained: :func:`load_run` gives a :class:`TrainedRun` of callable
  :class:`Policy` objects with their front and held-out returns, and the :class:`Episode`
  seeds that replay the engine's episodes; :func:`evaluate_run` evaluates them with the run's
  own settings; :func:`evaluate_policies` evaluates weight vectors on an environment;
- measure: :func:`hypervolume_at` (HV at a reference point, reward units),
  :func:`hypervolume` (normalised by a reference front), :func:`igd_plus`, :func:`gd_plus`,
  :func:`expected_utility`;
- build on it: :class:`OMOPSO` (the pymoo algorithm), :func:`make_problem` (the pymoo problem
  of an environment; its ``res.F`` holds negated returns, since pymoo minimises).

Every result of this package is in reward units, higher is better, except pymoo's own ``F``.
Errors a user can fix are :class:`UserError`, one line.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from .core.moved import install as _install_moved_paths
from .core.opengl import guard_mujoco_import

try:
    __version__ = version("omopso-rl")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

# first, so that a MUJOCO_GL only drawing needs cannot stop MuJoCo's import, wherever it happens
guard_mujoco_import()
_install_moved_paths()  # old module paths (omopso_rl.runner, ...) import their new modules

# The public names, each imported from its module when first used: importing the package (and
# so `omopso-rl --help`) imports neither MuJoCo nor the numerical stack.
_MODULES = {
    "train": "api",
    "run_study": "api",
    "write_report": "api",
    "compare_setups": "api",
    "hypervolume_at": "api",
    "RunSpec": "run.runner",
    "load_run": "run.trained",
    "TrainedRun": "run.trained",
    "Policy": "run.trained",
    "Episode": "run.trained",
    "evaluate_run": "run.trained",
    "evaluate_policies": "evaluation",
    "hypervolume": "analysis.indicators",
    "igd_plus": "analysis.indicators",
    "gd_plus": "analysis.indicators",
    "expected_utility": "analysis.indicators",
    "OMOPSO": "algorithms.omopso",
    "make_problem": "evaluation.problem",
    "UserError": "core.errors",
}

__all__ = [
    "train",
    "run_study",
    "write_report",
    "compare_setups",
    "hypervolume_at",
    "RunSpec",
    "load_run",
    "TrainedRun",
    "Policy",
    "Episode",
    "evaluate_run",
    "evaluate_policies",
    "hypervolume",
    "igd_plus",
    "gd_plus",
    "expected_utility",
    "OMOPSO",
    "make_problem",
    "UserError",
    "__version__",
]

if TYPE_CHECKING:  # what a type checker and an editor see
    from .algorithms.omopso import OMOPSO
    from .analysis.indicators import expected_utility, gd_plus, hypervolume, igd_plus
    from .api import compare_setups, hypervolume_at, run_study, train, write_report
    from .core.errors import UserError
    from .evaluation import evaluate_policies
    from .evaluation.problem import make_problem
    from .run.runner import RunSpec
    from .run.trained import Episode, Policy, TrainedRun, evaluate_run, load_run


def __getattr__(name: str) -> Any:
    if name not in _MODULES:
        raise AttributeError(f"module 'omopso_rl' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_MODULES[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
