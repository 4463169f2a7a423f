"""On ``PYTHONPATH``: torch, morl-baselines and wandb cannot be imported, as where the
optional ``morl`` extra is not installed (also in the subprocesses the tests start).

``PYTHONPATH=$PWD/tests/without_morl make test-fast`` checks that the fast tier needs none of them.
"""

import sys

_MISSING = ("torch", "morl_baselines", "wandb")


class _WithoutMorl:
    """A finder that answers every import of those packages with ModuleNotFoundError."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in _MISSING:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, _WithoutMorl())
