"""How close to its obstacles a rigid team must drive to match the paper on each scenario.

For each scenario file it prints the per-robot shortest-path ratio of
``testbed.reachability.check_scenario_map`` (robots free to part) and the rigid-team estimate
of ``testbed.reachability.team_clearance_ratios`` at several clearances, beside the paper's
ratio. A clearance whose estimate exceeds the paper's ratio is one at which no team can
match the paper on that map.

Run: ``python scripts/clearance_profile.py [scenarios/*.toml] [--clearance 1.0 1.2 ...]``.
"""

from __future__ import annotations

from pathlib import Path

from testbed._cli import ArgParser, positive_float, run_cli
from testbed.errors import TestbedError
from testbed.results.paper import PAPER, paper_ratio
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import check_scenario_map, world_clearance_ratios
from testbed.sim.world import build_world

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = ArgParser(prog="scripts/clearance_profile.py", description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", type=Path,
                   default=sorted((ROOT / "scenarios").glob("*.toml")))
    p.add_argument("--clearance", nargs="+", type=positive_float,
                   default=[1.0, 1.1, 1.2, 1.3, 1.5])
    p.add_argument("--spacing", type=positive_float, default=0.125,
                   help="grid of the team's centre [m]")
    a = p.parse_args(argv)

    def body() -> int:
        head = " | ".join(f"team, {c:g} m" for c in a.clearance)
        print(f"| scenario | per robot, threshold | {head} | paper |")
        print("| --- | --- | " + " | ".join("---" for _ in a.clearance) + " | --- |")
        for path in a.scenarios:
            world = build_world(load_scenario(path))
            try:
                team = world_clearance_ratios(world, a.clearance, spacing_m=a.spacing)
            except ValueError as exc:  # a grid too large to search
                raise TestbedError(f"{path}: {exc}") from None
            name = world.scenario.name
            paper = f"{paper_ratio(name):.3f}" if name in PAPER else "-"
            cells = " | ".join(f"{r:.3f}" for r in team)
            print(f"| {name} | {check_scenario_map(world).shortest_ratio:.3f} | {cells} | "
                  f"{paper} |", flush=True)
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
