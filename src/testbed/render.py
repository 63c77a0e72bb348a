"""CLI: ``python -m testbed.render``: a headless MuJoCo video of an episode (mp4)."""

from __future__ import annotations

import ctypes.util
import os
import sys

from testbed.cli import ArgParser, int_at_least, path_arg, positive_float, prepare_out_file, run_cli
from testbed.errors import TestbedError

_GL_LIBS = {  # MUJOCO_GL value -> (shared library to look for, Debian packages)
    "egl": ("EGL", "libegl1 libegl-mesa0 libgbm1 libgl1-mesa-dri"),
    "osmesa": ("OSMesa", "libosmesa6"),
}


VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")  # containers that take libx264


class RenderError(TestbedError):
    """Headless rendering is not possible here, or its inputs are wrong."""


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


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.render", description=__doc__)
    p.add_argument("--scenario", type=path_arg, required=True, help="scenario TOML file")
    p.add_argument("--controller", default=None,
                   help="controller JSON file or 'apf' (default: the trained one in models/)")
    p.add_argument("--history", type=path_arg, default=None,
                   help="replay this history.npz from `evaluate` instead of simulating")
    p.add_argument("--physics", choices=("mujoco", "kinematic"), default="mujoco")
    p.add_argument("--camera", choices=("chase", "top"), default="chase")
    p.add_argument("--fps", type=int_at_least(1), default=20)
    p.add_argument("--speed", type=positive_float, default=4.0,
                   help="simulated seconds per video second (default 4)")
    p.add_argument("--max-seconds", type=positive_float, default=None,
                   help="render at most this much SIMULATED time from the start (the video "
                        "lasts that / --speed: 10 s at the default speed 4 is 2.5 s of video)")
    p.add_argument("--width", type=int_at_least(16), default=960)
    p.add_argument("--height", type=int_at_least(16), default=544)
    p.add_argument("--out", type=path_arg, required=True, help="output .mp4")
    args = p.parse_args(argv)

    def body() -> int:
        prepare_out_file(args.out, VIDEO_SUFFIXES)
        configure_gl()
        from testbed.video import render_video

        frames = render_video(args.scenario, args.out, controller=args.controller,
                              history=args.history, physics=args.physics, camera=args.camera,
                              fps=args.fps, speed=args.speed, max_seconds=args.max_seconds,
                              width=args.width, height=args.height)
        print(f"wrote {args.out} ({frames} frames, {frames / args.fps:.1f} s of video at "
              f"{args.fps} fps, {args.speed:g} simulated s per video s)")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
