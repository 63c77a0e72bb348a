"""CLI: ``python -m testbed.map --scenario S.toml --out DIR``: a scenario's maps and MJCF scene."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from testbed._cli import ArgParser, add_scenario_option, path_arg, run_cli, scenario_argument

if TYPE_CHECKING:
    from testbed.scenario.spec import MapSpec
    from testbed.terrain.elevation import ElevationMap
    from testbed.terrain.rocks import Rocks
    from testbed.terrain.traversability import TraversabilityMap


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.map",
                       description="A scenario's maps: elevation, traversability, the prior "
                                   "map and its rocks, and the MJCF scene.",
                       example="python -m testbed.map --scenario test-2-rocks --out runs/map")
    add_scenario_option(parser, "[team] and [limits] may be left out: then the terrain alone "
                        "is analysed, and no scene.xml is written")
    parser.add_argument("positional", type=scenario_argument, nargs="*", metavar="SCENARIO",
                        help="scenario files, as --scenario (the older form)")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory (the "
                        "files of each scenario are named after it)")
    args = parser.parse_args(argv)
    scenarios = [*args.positional, *(args.scenario or [])]
    if not scenarios:
        parser.error("give a scenario: --scenario S.toml")

    def body() -> int:
        from testbed._io import prepare_out_dir
        from testbed.scenario.load import load_map_spec

        for scenario in scenarios:  # every input before any output
            load_map_spec(scenario)
        prepare_out_dir(args.out)
        for scenario in scenarios:
            _write(scenario, args.out)
        return 0

    return run_cli(body)


def _write(scenario: Path, out: Path) -> None:
    """Write one scenario's maps into ``out`` and print their paths."""
    from testbed.results.maps import grid_line, grid_record, write_maps, write_prior_maps
    from testbed.scenario.load import load_map_spec
    from testbed.scenario.spec import MapSpec
    from testbed.sim.world import analysed_terrain, build_world

    spec = load_map_spec(scenario)
    world = None if isinstance(spec, MapSpec) else build_world(spec)
    elevation, tmap = analysed_terrain(spec) if world is None else (world.elevation,
                                                                     world.tmap)
    paths = write_maps(spec.name, elevation, tmap, out, world)
    rocks = spec.terrain.rocks
    if spec.prior is not None or rocks is not None:  # the map the team knows, beside
        prior_elevation, prior_tmap, drawn = _prior(spec) if world is None else (
            world.prior_elevation, world.prior_tmap, world.rocks)
        team = None if world is None else world.scenario.team
        paths += write_prior_maps(
            spec.name, tmap, prior_elevation, prior_tmap, out, drawn,
            0.0 if rocks is None else rocks.detect_m,
            None if team is None else team.initial, None if team is None else team.target)
    print(grid_line(grid_record(elevation)))
    for path in paths:
        print(path)
    if world is None:
        print("no [team] in the scenario: the terrain alone was analysed (no scene.xml)")


def _prior(spec: MapSpec) -> tuple[ElevationMap, TraversabilityMap, Rocks | None]:
    """A map file's prior map, its traversability and its truth's rocks (with no [team], no
    rock is kept clear of robots)."""
    from testbed.terrain.sources import build_maps
    from testbed.terrain.traversability import analyze

    maps = build_maps(spec.terrain, spec.prior)
    tr = spec.traversability
    return maps.prior, analyze(maps.prior, tr.patch_half_width, tr.max_slope_deg), maps.rocks


if __name__ == "__main__":
    sys.exit(main())
