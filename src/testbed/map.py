"""CLI: ``python -m testbed.map SCENARIO.toml --out DIR``: a scenario's maps and MJCF scene."""

from __future__ import annotations

import sys

from testbed._cli import ArgParser, path_arg, run_cli


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.map", description=__doc__)
    parser.add_argument("scenario", type=path_arg,
                        help="scenario TOML file ([team] and [limits] may be left out: then "
                             "the terrain alone is analysed, and no scene.xml is written)")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory")
    args = parser.parse_args(argv)

    def body() -> int:
        from testbed._io import prepare_out_dir
        from testbed.results.maps import grid_line, grid_record, write_maps
        from testbed.scenario.load import load_map_spec
        from testbed.scenario.spec import MapSpec
        from testbed.sim.world import analysed_terrain, build_world

        prepare_out_dir(args.out)
        spec = load_map_spec(args.scenario)
        world = None if isinstance(spec, MapSpec) else build_world(spec)
        elevation, tmap = analysed_terrain(spec) if world is None else (world.elevation,
                                                                         world.tmap)
        paths = write_maps(spec.name, elevation, tmap, args.out, world)
        print(grid_line(grid_record(elevation)))
        for path in paths:
            print(path)
        if world is None:
            print("no [team] in the scenario: the terrain alone was analysed (no scene.xml)")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
