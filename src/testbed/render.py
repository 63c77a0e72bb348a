"""CLI: ``python -m testbed.render``: a headless MuJoCo video of an episode (mp4)."""

from __future__ import annotations

import sys

from testbed._cli import (
    CONTROLLER_HELP,
    ArgParser,
    add_fault_options,
    add_scenario_option,
    int_at_least,
    path_arg,
    positive_float,
    run_cli,
)
from testbed.sim.physics import BACKENDS

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")  # containers that take libx264


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.render",
                  description="A headless MuJoCo video of an episode (mp4), simulated or "
                              "replayed from evaluate's history.npz.",
                  example="python -m testbed.render --scenario test-2 --out runs/test-2.mp4")
    add_scenario_option(p, "one video each (with several, --out is a directory)",
                        required=True)
    p.add_argument("--controller", default=None, help=CONTROLLER_HELP)
    p.add_argument("--history", type=path_arg, default=None,
                   help="replay this history.npz from `evaluate` instead of simulating (one "
                        "scenario)")
    p.add_argument("--physics", choices=BACKENDS, default="mujoco",
                   help="the simulator of the episode filmed")
    p.add_argument("--camera", choices=("chase", "top"), default="chase",
                   help="chase: behind the team, looking at its targets; top: straight down "
                        "on the region the episode uses")
    p.add_argument("--fps", type=int_at_least(1), default=20, help="video frames per second")
    p.add_argument("--speed", type=positive_float, default=4.0,
                   help="simulated seconds per video second")
    p.add_argument("--max-time-s", "--max-seconds", dest="max_time_s", type=positive_float,
                   default=None,
                   help="render at most this much SIMULATED time from the start (the video "
                        "lasts that / --speed: 10 s at the default speed 4 is 2.5 s of video; "
                        "default: the whole episode)")
    p.add_argument("--width", type=int_at_least(16), default=960, help="frame width [px]")
    p.add_argument("--height", type=int_at_least(16), default=544, help="frame height [px]")
    p.add_argument("--out", type=path_arg, required=True,
                   help="output .mp4 (with several scenarios, a directory for one SCENARIO.mp4 "
                        "each)")
    add_fault_options(p)
    args = p.parse_args(argv)
    if args.history is not None and len(args.scenario) > 1:
        p.error("--history replays one episode: give one --scenario")

    def body() -> int:
        from testbed._io import prepare_out_dir, prepare_out_file
        from testbed.results.gl import configure_gl

        several = len(args.scenario) > 1
        if several:
            prepare_out_dir(args.out)
        else:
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

        check_video_settings(args.fps, args.speed, args.max_time_s, args.width, args.height)
        worlds = [load_world(s) for s in args.scenario]  # every input before any episode
        controller = None if args.history else load_controller(args.controller)[0]
        for world in worlds:
            out = args.out / f"{world.scenario.name}.mp4" if several else args.out
            if args.history:
                hist = load_history(args.history, world)
            else:
                hist = simulate_history(world, controller, args.physics, args.fault,
                                        args.fault_seed)
            frames = render_video(world, hist, out, camera=args.camera, fps=args.fps,
                                  speed=args.speed, max_seconds=args.max_time_s,
                                  width=args.width, height=args.height)
            print(f"wrote {out} ({frames} frames, {frames / args.fps:.1f} s of video at "
                  f"{args.fps} fps, {args.speed:g} simulated s per video s)")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
