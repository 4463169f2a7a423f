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

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("omopso-rl")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

from .core.opengl import import_mujoco  # noqa: E402

import_mujoco()  # first, so that a MUJOCO_GL only drawing needs cannot stop the import

from .algorithms.omopso import OMOPSO  # noqa: E402
from .analysis.indicators import expected_utility, gd_plus, hypervolume, igd_plus  # noqa: E402
from .api import hypervolume_at, run_study, train, write_report  # noqa: E402
from .core.errors import UserError  # noqa: E402
from .core.moved import install as _install_moved_paths  # noqa: E402
from .evaluation import evaluate_policies  # noqa: E402
from .evaluation.problem import make_problem  # noqa: E402
from .run.runner import RunSpec  # noqa: E402
from .run.trained import Episode, Policy, TrainedRun, evaluate_run, load_run  # noqa: E402

_install_moved_paths()  # old module paths (omopso_rl.runner, ...) import their new modules

__all__ = [
    "train",
    "RunSpec",
    "run_study",
    "write_report",
    "load_run",
    "TrainedRun",
    "Policy",
    "Episode",
    "evaluate_run",
    "evaluate_policies",
    "hypervolume_at",
    "hypervolume",
    "igd_plus",
    "gd_plus",
    "expected_utility",
    "OMOPSO",
    "make_problem",
    "UserError",
    "__version__",
]
