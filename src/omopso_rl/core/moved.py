"""The package's old module paths, each importable still as the module that holds it now.

The modules moved into the layers' folders (docs/architecture.md). Importing an old path
(``omopso_rl.runner``, say) gives the module of its new path, the same object, with a
``DeprecationWarning`` naming the new path; :func:`install` puts the finder that does so on
``sys.meta_path`` (the package does, on import). ``omopso_rl.jobs`` is now the job layer's
package, whose missing names are looked up in :mod:`omopso_rl.jobs.service`.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from types import ModuleType

# old module path -> the module that holds it now
MOVED = {
    "omopso_rl.archive": "omopso_rl.core.dominance",
    "omopso_rl.envs": "omopso_rl.core.envs",
    "omopso_rl.errors": "omopso_rl.core.errors",
    "omopso_rl.opengl": "omopso_rl.core.opengl",
    "omopso_rl.policies": "omopso_rl.core.policies",
    "omopso_rl.resources": "omopso_rl.core.memory",
    "omopso_rl.seeding": "omopso_rl.core.seeding",
    "omopso_rl.settings": "omopso_rl.core.run_settings",
    "omopso_rl.testproblems": "omopso_rl.core.testproblems",
    "omopso_rl.tomlfile": "omopso_rl.core.tomlfile",
    "omopso_rl.problem": "omopso_rl.evaluation.problem",
    "omopso_rl.operators": "omopso_rl.algorithms.omopso.operators",
    "omopso_rl.local_search": "omopso_rl.algorithms.omopso.local_search",
    "omopso_rl.algorithms.omopso_settings": "omopso_rl.algorithms.omopso.parameters",
    "omopso_rl.algorithms.omopso_archive": "omopso_rl.algorithms.omopso.archive",
    "omopso_rl.algorithms.velocity": "omopso_rl.algorithms.omopso.velocity",
    "omopso_rl.algorithms.mutation": "omopso_rl.algorithms.omopso.mutation",
    "omopso_rl.algorithms.member_evaluations": "omopso_rl.algorithms.omopso.member_evaluations",
    "omopso_rl.indicators": "omopso_rl.analysis.indicators",
    "omopso_rl.plots": "omopso_rl.analysis.plots",
    "omopso_rl.statistics": "omopso_rl.analysis.summary",
    "omopso_rl.pairwise": "omopso_rl.analysis.rank_tests",
    "omopso_rl.winner_tests": "omopso_rl.analysis.winner_tests",
    "omopso_rl.runner": "omopso_rl.run.runner",
    "omopso_rl.runfolder": "omopso_rl.run.folder",
    "omopso_rl.runconfig": "omopso_rl.run.config",
    "omopso_rl.heldout": "omopso_rl.run.held_out",
    "omopso_rl.outputs": "omopso_rl.run.outputs",
    "omopso_rl.render": "omopso_rl.run.render",
    "omopso_rl.pairing": "omopso_rl.run.paired_trials",
    "omopso_rl.reuse": "omopso_rl.jobs.reuse",
    "omopso_rl.executors": "omopso_rl.jobs.executors",
    "omopso_rl.progress": "omopso_rl.jobs.progress",
    "omopso_rl.locks": "omopso_rl.jobs.locks",
    "omopso_rl.report.utility": "omopso_rl.report.utility_table",
    "omopso_rl.report.numbers": "omopso_rl.report.indicator_values",
    "omopso_rl.report.page": "omopso_rl.report.index_page",
    "omopso_rl.sensitivity.settings": "omopso_rl.sensitivity.file",
}


class _Alias(importlib.abc.Loader):
    """Loads an old path as the module of its new path."""

    def __init__(self, new: str) -> None:
        self.new = new
        self.spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} is now {self.new}; import it from there", DeprecationWarning, stacklevel=2
        )
        module = importlib.import_module(self.new)
        self.spec = module.__spec__  # the import system sets the old path's; put it back
        return module

    def exec_module(self, module: ModuleType) -> None:
        module.__spec__ = self.spec


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED`."""

    def find_spec(self, name, path=None, target=None):
        new = MOVED.get(name)
        if new is None:
            return None
        return importlib.util.spec_from_loader(name, _Alias(new))


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(finder, MovedFinder) for finder in sys.meta_path):
        sys.meta_path.append(MovedFinder())
