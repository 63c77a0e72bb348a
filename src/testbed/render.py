"""CLI: ``python -m testbed.render``: a headless MuJoCo video of an episode (mp4)."""

from __future__ import annotations

import sys

from testbed._cli import (
    ArgParser,
    add_fault_options,
    int_at_least,
    path_arg,
    positive_float,
    run_cli,
)

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")  # containers that take libx264


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.render", description=__doc__)
    p.add_argument("--scenario", type=path_arg, required=True, help="scenario TOML file")
    p.add_argument("--controller", default=None,
                   help="controller JSON file or 'apf' (default: the best one in models/)")
    p.add_argument("--history", type=path_arg, default=None,
                   help="replay this history.npz from `evaluate` instead of simulating")
    p.add_argument("--physics", choices=("mujoco", "kinematic"), default="mujoco")
    p.add_argument("--camera", choices=("chase", "top"), default="chase",
                   help="chase: behind the team, looking at its targets; top: straight down "
                        "on the region the episode uses")
    p.add_argument("--fps", type=int_at_least(1), default=20)
    p.add_argument("--speed", type=positive_float, default=4.0,
                   help="simulated seconds per video second (default 4)")
    p.add_argument("--max-seconds", type=positive_float, default=None,
                   help="render at most this much SIMULATED time from the start (the video "
                        "lasts that / --speed: 10 s at the default speed 4 is 2.5 s of video)")
    p.add_argument("--width", type=int_at_least(16), default=960)
    p.add_argument("--height", type=int_at_least(16), default=544)
    p.add_argument("--out", type=path_arg, required=True, help="output .mp4")
    add_fault_options(p)
    args = p.parse_args(argv)

    def body() -> int:
        from testbed._io import prepare_out_file
        from testbed.results.gl import configure_gl

        prepare_out_file(args.out, VIDEO_SUFFIXES)
        configure_gl()  # before MuJoCo is imported
        from testbed.control.files import load_controller
        from testbed.results.video import (
            check_video_settings,
            load_history,
            render_video,
            simulate_history,
        )
        from testbed.sim.world import load_world

        check_video_settings(args.fps, args.speed, args.max_seconds, args.width, args.height)
        world = load_world(args.scenario)
        if args.history:
            hist = load_history(args.history, world)
        else:
            hist = simulate_history(world, load_controller(args.controller)[0], args.physics,
                                    args.fault, args.fault_seed)
        frames = render_video(world, hist, args.out, camera=args.camera, fps=args.fps,
                              speed=args.speed, max_seconds=args.max_seconds,
                              width=args.width, height=args.height)
        print(f"wrote {args.out} ({frames} frames, {frames / args.fps:.1f} s of video at "
              f"{args.fps} fps, {args.speed:g} simulated s per video s)")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
