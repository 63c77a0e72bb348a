"""CLI: ``python -m testbed.report``: the paper's five scenarios in MuJoCo, figures, summary."""

from __future__ import annotations

import sys

from testbed._cli import (
    CONTROLLER_HELP,
    ArgParser,
    add_scenario_option,
    path_arg,
    progress_bar,
    run_cli,
)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.report",
                  description="The paper's five scenarios (or others) in MuJoCo: the paper's "
                              "table beside this run's, figures, videos, summary.md.",
                  example="python -m testbed.report --out runs/report")
    p.add_argument("--controller", default=None, help=CONTROLLER_HELP)
    add_scenario_option(p, "default: the paper's five")
    p.add_argument("--videos", action="store_true",
                   help="also film the trained controller's episodes (chase camera, mp4)")
    p.add_argument("--out", type=path_arg, required=True, help="output directory")
    args = p.parse_args(argv)

    def body() -> int:
        from testbed import _repo
        from testbed._io import prepare_out_dir
        from testbed.control.files import load_controller
        from testbed.results.report import write_report
        from testbed.sim.world import load_world

        controller, source = load_controller(args.controller)
        paths = args.scenario or _repo.paper_scenarios()
        worlds = [load_world(path) for path in paths]  # every input before any episode
        prepare_out_dir(args.out)
        bar = progress_bar(len(worlds), "scenarios")
        summary = write_report(controller, source, worlds, paths, args.out, args.videos,
                               paper_scenarios=args.scenario is None,
                               on_scenario=lambda done, total: bar.update(1))
        bar.close()
        print(summary.read_text())
        print(f"wrote {summary}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
