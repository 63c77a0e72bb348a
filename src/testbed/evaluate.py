"""CLI: ``python -m testbed.evaluate``: run a controller on scenarios, write metrics, histories."""

from __future__ import annotations

import sys

from testbed._cli import (
    CONTROLLER_HELP,
    ArgParser,
    add_fault_options,
    add_scenario_option,
    path_arg,
    progress_bar,
    run_cli,
)
from testbed.sim.physics import BACKENDS


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.evaluate",
                       description="Run a controller on scenarios; write each episode's "
                                   "metrics, history and figures.",
                       example="python -m testbed.evaluate --scenario test-1 test-2 "
                               "--controller apf --out runs/eval")
    add_scenario_option(parser, "default: the paper's five")
    parser.add_argument("--controller", default=None, help=CONTROLLER_HELP)
    parser.add_argument("--physics", choices=BACKENDS, default="mujoco",
                        help="the simulator: MuJoCo, or the kinematic stand-in (no terrain "
                             "contact; fast, for tests)")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    add_fault_options(parser)
    args = parser.parse_args(argv)

    def body() -> int:
        from testbed import _repo
        from testbed._io import prepare_out_dir
        from testbed.control.files import load_controller
        from testbed.results.evaluation import evaluate, format_row
        from testbed.sim.world import load_world

        controller, source = load_controller(args.controller)
        paths = args.scenario or _repo.paper_scenarios()
        worlds = [load_world(p) for p in paths]  # every input before any episode
        prepare_out_dir(args.out)  # before the episodes, so a bad --out costs nothing
        bar = progress_bar(len(worlds), "episodes") if len(worlds) > 1 else None
        metrics = evaluate(worlds, controller, source, args.physics, args.out,
                           figures=not args.no_figures, fault=args.fault,
                           fault_seed=args.fault_seed,
                           on_episode=None if bar is None else lambda m: bar.update(1))
        if bar is not None:
            bar.close()
        for world, m in zip(worlds, metrics, strict=True):
            print(format_row(m, world))
        print(f"wrote {args.out}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
