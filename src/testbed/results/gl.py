"""Headless OpenGL for MuJoCo: EGL or OSMesa, chosen before MuJoCo is imported."""

from __future__ import annotations

import ctypes.util
import os

from testbed.errors import RenderError

_GL_LIBS = {  # MUJOCO_GL value -> (shared library to look for, Debian packages)
    "egl": ("EGL", "libegl1 libegl-mesa0 libgbm1 libgl1-mesa-dri"),
    "osmesa": ("OSMesa", "libosmesa6"),
}


def configure_gl() -> str:
    """Choose a headless OpenGL backend before MuJoCo is imported, and return it.

    ``MUJOCO_GL`` wins when set. With no display, the first of egl, osmesa whose library is
    installed is chosen; without either, a RenderError names the Debian packages to install.
    """
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return "glfw"
    for backend, (lib, _) in _GL_LIBS.items():
        if ctypes.util.find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            if backend == "osmesa":
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            return backend
    hint = " or ".join(f"'apt-get install {pkgs}' ({b})" for b, (_, pkgs) in _GL_LIBS.items())
    raise RenderError(f"no display and no headless OpenGL library found: {hint}")
