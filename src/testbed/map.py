"""CLI: ``python -m testbed.map SCENARIO.toml --out DIR``: a scenario's maps and MJCF scene."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from testbed.cli import ArgParser, path_arg, prepare_out_dir, run_cli
from testbed.scenario import load_scenario
from testbed.world import build_world


def write_maps(scenario_path: Path, out: Path) -> list[Path]:
    """Write elevation.npy, slope_deg.npy, traversable.npy, map.png and scene.xml.

    The arrays use the ``file`` source's orientation: ``array[r, c]`` is the cell at
    ``y = r * dy``, ``x = c * dx``, with row 0 at the lower edge.

    Returns:
        The paths written.
    """
    from testbed.plots import plot_map

    scenario = load_scenario(scenario_path)
    world = build_world(scenario)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, arr in (("elevation", world.elevation.elevation),
                      ("slope_deg", world.tmap.slope_deg),
                      ("traversable", world.tmap.traversable)):
        np.save(out / f"{name}.npy", arr)
        paths.append(out / f"{name}.npy")
    paths.append(plot_map(world.elevation, world.tmap, out / "map.png",
                          scenario.team.initial, scenario.team.target,
                          title=f"{scenario.name}: {world.elevation.source}"))
    paths.append(world.to_xml(out))
    return paths


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.map", description=__doc__)
    parser.add_argument("scenario", type=path_arg, help="scenario TOML file")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory")
    args = parser.parse_args(argv)

    def body() -> int:
        prepare_out_dir(args.out)
        for path in write_maps(args.scenario, args.out):
            print(path)
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
