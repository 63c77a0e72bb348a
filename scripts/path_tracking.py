"""How closely a guided controller's robots keep to their paths of the plan, map by map.

For each map it runs the controller in MuJoCo (one lockstep batch) and prints how the
episode ended and, summed over the robots, each robot's mean distance from its own path over
the episode (`testbed.control.guided.RobotPaths.off_path`: the quantity the fitness's
``tracking`` term weighs), with the largest distance of any robot at any step. The maps: the
generated ones of ``--seeds`` (`testbed.scenario.generate.map_spec`, as training and the
benchmark make them; training's are 20000.., the benchmark's 5000..) and any scenario files.

Run: ``python scripts/path_tracking.py CONTROLLER [--seeds 20000 20003 5039 ...]
[--scenario FILE ...]``.
"""

from __future__ import annotations

from pathlib import Path

from testbed._cli import ArgParser, run_cli
from testbed.control.files import load_controller
from testbed.control.guided import SPACING_M, GuidedController, RobotPaths
from testbed.episodes.runner import run_episodes
from testbed.errors import TestbedError
from testbed.planning.guide import guide_points
from testbed.scenario.generate import generate, map_spec
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


def main(argv: list[str] | None = None) -> int:
    p = ArgParser(prog="scripts/path_tracking.py", description=__doc__.splitlines()[0])
    p.add_argument("controller", help="a guided controller file (controller.json)")
    p.add_argument("--seeds", nargs="*", type=int, default=[20000, 20003, 20006, 20009])
    p.add_argument("--scenario", nargs="*", type=Path, default=[])
    a = p.parse_args(argv)

    def body() -> int:
        ctrl, _ = load_controller(a.controller)
        if not isinstance(ctrl, GuidedController):
            raise TestbedError(f"{a.controller}: not a guided controller (it has no plan)")
        worlds = [generate(s, map_spec(s)).world for s in a.seeds]
        worlds += [build_world(load_scenario(f)) for f in a.scenario]
        print("| map | end | sum over robots of mean distance from path [m] | max [m] |")
        print("| --- | --- | --- | --- |")
        for w, r in zip(worlds, run_episodes(worlds, ctrl, "mujoco"), strict=True):
            off = RobotPaths.of(guide_points(w, ctrl.guidance), SPACING_M).off_path(r.robot_pos)
            print(f"| {w.scenario.name} | {r.reason} | {off.mean(axis=0).sum():.3f} | "
                  f"{off.max():.2f} |", flush=True)
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
