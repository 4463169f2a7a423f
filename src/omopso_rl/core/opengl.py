"""The headless OpenGL that MuJoCo's offscreen renderer draws with, chosen by ``MUJOCO_GL``.

``egl`` (the default) or ``osmesa`` run on the CPU through Mesa's llvmpipe. ``MUJOCO_GL`` matters
only where drawing starts (:func:`use_headless_gl`, called by :func:`open_renderer`), which is
where the backend is chosen and ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` are set. Importing the
package changes neither: a value that would make MuJoCo fail to import (one it does not know, or
a backend whose library is missing) is set aside only while :func:`import_mujoco` imports it, so
that everything but drawing works, and ``render`` reports the value in one line.

MuJoCo is imported inside the functions below on purpose: this module decides how it is
imported.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import importlib
import importlib.abc
import os
import platform
import sys
from collections.abc import Iterator

from .errors import UserError

# MUJOCO_GL value -> (shared library it loads, Debian packages that provide a CPU renderer)
HEADLESS_GL = {
    "egl": ("EGL", "libegl1 libgl1-mesa-dri"),
    "osmesa": ("OSMesa", "libosmesa6"),
}


def _no_opengl(backend: str, reason: str | BaseException) -> UserError:
    packages = HEADLESS_GL[backend][1]
    reason = " ".join(str(reason).split()).split(". ")[0].rstrip(".")
    return UserError(
        f"no OpenGL for offscreen rendering (MUJOCO_GL={backend}: {reason}); "
        f"install Debian's {packages} (apt-get install {packages})"
    )


# The values of MUJOCO_GL that MuJoCo accepts here (it refuses to import with any other): the
# OpenGL backends of this system, and words that switch its choice on or off.
_GL_BACKENDS = {"Linux": ("egl", "osmesa", "glx"), "Windows": ("wgl",), "Darwin": ("cgl",)}.get(
    platform.system(), ()
) + ("glfw",)
_MUJOCO_GL_VALUES = (
    _GL_BACKENDS
    + ("", "enable", "enabled", "on", "true", "1")
    + (
        "disable",
        "disabled",
        "off",
        "false",
        "0",
    )
)


def _requested_gl() -> str:
    """``MUJOCO_GL`` as MuJoCo reads it."""
    return os.environ.get("MUJOCO_GL", "").strip().lower()


def import_mujoco() -> None:
    """Import MuJoCo even where ``MUJOCO_GL`` would make its import fail; the environment is
    left as it was.

    MuJoCo refuses to import when ``MUJOCO_GL`` is a value it does not know, or names a
    headless OpenGL that cannot be loaded; only drawing needs it, so such a value is set aside
    for the import alone, every use but drawing works, and drawing reports it in one line.
    """
    if "mujoco" in sys.modules:
        return
    with _gl_set_aside():
        importlib.import_module("mujoco")


@contextlib.contextmanager
def _gl_set_aside() -> Iterator[None]:
    """``MUJOCO_GL`` taken out of the environment for the block where MuJoCo would refuse it."""
    backend = _requested_gl()
    unknown = backend not in _MUJOCO_GL_VALUES
    missing = backend in HEADLESS_GL and ctypes.util.find_library(HEADLESS_GL[backend][0]) is None
    if "MUJOCO_GL" not in os.environ or not (unknown or missing):
        yield
        return
    value = os.environ.pop("MUJOCO_GL")
    try:
        yield
    finally:
        os.environ["MUJOCO_GL"] = value


class _SetAsideLoader(importlib.abc.Loader):
    """MuJoCo's own loader, run with ``MUJOCO_GL`` set aside where MuJoCo would refuse it."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        module.__loader__ = module.__spec__.loader = self.loader  # MuJoCo's, as without us
        with _gl_set_aside():
            self.loader.exec_module(module)


class _MuJoCoFinder(importlib.abc.MetaPathFinder):
    """Finds ``mujoco`` as the other finders do, and loads it with :class:`_SetAsideLoader`."""

    def find_spec(self, name, path=None, target=None):
        if name != "mujoco":
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _SetAsideLoader(spec.loader)
                return spec
        return None


def guard_mujoco_import() -> None:
    """Make every later import of MuJoCo, wherever it happens (this package's modules,
    Gymnasium's environments), an :func:`import_mujoco`: the package's ``__init__`` calls it,
    so that importing the package imports no MuJoCo (``omopso-rl --help`` stays fast) and a
    ``MUJOCO_GL`` only drawing needs still cannot stop the import."""
    if "mujoco" in sys.modules or any(isinstance(f, _MuJoCoFinder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _MuJoCoFinder())


def use_headless_gl() -> str:
    """Point MuJoCo's renderer at a headless OpenGL (``MUJOCO_GL``, default ``egl``).

    Returns the backend's name. Raises a one-line UserError naming the system package when its
    library is missing, or the values MuJoCo accepts when ``MUJOCO_GL`` is none of them. Other
    values (``glfw``, ``glx``) are left to MuJoCo.
    """
    backend = _requested_gl() or "egl"
    if backend not in _MUJOCO_GL_VALUES:
        raise UserError(
            f"MUJOCO_GL={backend} is not a value MuJoCo accepts; unset it (egl is the default) "
            f"or choose one of {', '.join(_GL_BACKENDS)}"
        )
    if backend not in HEADLESS_GL:
        return backend
    library = HEADLESS_GL[backend][0]
    if ctypes.util.find_library(library) is None:
        raise _no_opengl(backend, f"lib{library} not found")
    pyopengl = os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    if pyopengl.lower() != backend:
        raise UserError(
            f"PYOPENGL_PLATFORM={pyopengl} does not match MUJOCO_GL={backend}; unset one of them"
        )
    os.environ["MUJOCO_GL"] = backend
    # MuJoCo picks its OpenGL backend from MUJOCO_GL when it is first imported; choose again.
    from mujoco.rendering.classic import gl_context

    current = getattr(gl_context, "GLContext", None)
    if current is None or current.__module__ != f"mujoco.{backend}":
        try:
            importlib.reload(gl_context)
        except (ImportError, AttributeError, OSError) as error:
            raise _no_opengl(backend, error) from None
    return backend


def open_renderer(model, width: int, height: int):
    """A ``mujoco.Renderer`` of ``width`` x ``height`` pixels on a headless OpenGL."""
    import mujoco

    backend = use_headless_gl()
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except (ImportError, RuntimeError, AttributeError, OSError, mujoco.FatalError) as error:
        if backend in HEADLESS_GL:
            raise _no_opengl(backend, error) from None
        raise UserError(
            f"no OpenGL for offscreen rendering (MUJOCO_GL={backend}): {error}"
        ) from None


def check_opengl() -> None:
    """Raise the one-line UserError of :func:`open_renderer` now if no OpenGL can be had."""
    import mujoco

    open_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
