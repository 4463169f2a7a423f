"""Importing the package changes nothing outside it: not the environment, not matplotlib's backend.

The backends are chosen where drawing starts: MuJoCo's OpenGL when a renderer opens
(:mod:`omopso_rl.core.opengl`), and no matplotlib backend at all, since the figures are ``Figure``
objects written by the renderer of their file's format (:mod:`omopso_rl.analysis.plots`). Each check runs
in a fresh interpreter, where nothing has been imported yet.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.slow  # imports every module in fresh interpreters

# Import every module of the package (but __main__, which runs the command), then draw a
# figure; print what changed. Third-party packages are imported first, since some set variables
# of their own when imported: gymnasium sets PYGAME_HIDE_SUPPORT_PROMPT, and MuJoCo with
# MUJOCO_GL=egl sets PYOPENGL_PLATFORM (MuJoCo is imported first only where it can be: the
# package itself must import it under a MUJOCO_GL that MuJoCo refuses).
PROBE = textwrap.dedent(
    """
    import os, pkgutil, importlib, sys, tempfile
    import numpy, matplotlib, gymnasium, mo_gymnasium, pymoo, scipy, plotly, tqdm
    if sys.argv[1:] == ["mujoco"]:
        import mujoco
    backend = dict.__getitem__(matplotlib.rcParams, "backend")
    environ = dict(os.environ)
    import omopso_rl
    names = [m.name for m in pkgutil.walk_packages(omopso_rl.__path__, "omopso_rl.")]
    for name in names:
        if name != "omopso_rl.__main__":
            importlib.import_module(name)
    imported = [name for name in names if name in sys.modules]
    changed = sorted(k for k in set(environ) | set(os.environ) if environ.get(k) != os.environ.get(k))
    print("imported", len(imported), "of", len(names))
    print("environment", changed)
    print("backend", dict.__getitem__(matplotlib.rcParams, "backend") == backend)
    from omopso_rl.analysis.plots import plot_front
    with tempfile.TemporaryDirectory() as folder:
        files = plot_front(numpy.eye(2), ["a", "b"], os.path.join(folder, "front"))
        print("drawn", [os.path.getsize(f) > 0 for f in files])
    print("backend_after_drawing", dict.__getitem__(matplotlib.rcParams, "backend") == backend)
    print("pyplot", "matplotlib.pyplot" in sys.modules)
    """
)


def probe(*args: str, **environment: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "MUJOCO_GL")}
    env.update(environment)  # no MPLBACKEND: matplotlib's backend is left for it to choose
    result = subprocess.run(
        [sys.executable, "-c", PROBE, *args], capture_output=True, text=True, env=env, timeout=600
    )
    assert result.returncode == 0, result.stderr
    lines = dict(line.split(" ", 1) for line in result.stdout.strip().splitlines())
    return lines


@pytest.mark.parametrize("mujoco_gl", [None, "egl", "bogus"], ids=["unset", "egl", "refused"])
def test_importing_every_module_leaves_the_environment_and_matplotlib_alone(mujoco_gl):
    environment = {} if mujoco_gl is None else {"MUJOCO_GL": mujoco_gl}
    result = probe(*([] if mujoco_gl == "bogus" else ["mujoco"]), **environment)
    count, _, total = result["imported"].split()
    assert int(count) == int(total) - 1 > 40  # every module but __main__
    assert result["environment"] == "[]"
    assert result["backend"] == "True"
    assert result["drawn"] == "[True, True]"  # PNG and SVG, headless
    assert result["backend_after_drawing"] == "True"  # drawing chooses no backend either
    assert result["pyplot"] == "False"
