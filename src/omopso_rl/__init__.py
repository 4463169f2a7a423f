"""omopso-rl: multi-objective reinforcement learning by particle swarm and evolutionary search."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("omopso-rl")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

from .core.opengl import import_mujoco  # noqa: E402

import_mujoco()  # first, so that a MUJOCO_GL only drawing needs cannot stop the import

from .algorithms.omopso import OMOPSO  # noqa: E402
from .core.moved import install as _install_moved_paths  # noqa: E402
from .evaluation import evaluate_policies  # noqa: E402
from .evaluation.problem import make_problem  # noqa: E402

_install_moved_paths()  # old module paths (omopso_rl.runner, ...) import their new modules

__all__ = ["OMOPSO", "evaluate_policies", "make_problem", "__version__"]
