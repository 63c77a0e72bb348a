"""CLI: ``python -m testbed.map SCENARIO.toml --out DIR``: a scenario's maps and MJCF scene."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from testbed.cli import ArgParser, path_arg, prepare_out_dir, run_cli


def grid_record(elevation: Any) -> dict[str, Any]:  # noqa: ANN401 - a terrain.ElevationMap
    """The grid of the written arrays: shape, cell sizes, orientation and, for a DEM, where
    cell [0, 0] lies in the raster's CRS (JSON-ready)."""
    ny, nx = elevation.shape
    doc: dict[str, Any] = {
        "shape": [ny, nx], "dx_m": elevation.dx, "dy_m": elevation.dy,
        "extent_m": list(elevation.extent),
        "orientation": "array[r, c] is the cell centred at x = c * dx_m, y = r * dy_m; row 0 "
                       "is the south edge, x points east, y north; the map frame's origin is "
                       "the centre of cell [0, 0]",
        "source": elevation.source, "crs": None,
    }
    g = elevation.georef
    if g is not None:
        doc["crs"] = {
            "crs": g.crs, "units": g.crs_units, "origin": list(g.origin),
            "origin_is": "CRS coordinates (x, y; lon, lat if geographic) of the centre of cell "
                         "[0, 0]",
            "pixel_size": list(g.pixel_size), "raster_size": list(g.raster_size),
            "window": list(g.window) if g.window else None,
            "window_is": "[col_off, row_off, width, height] in raster pixels, counted from the "
                         "raster's top-left (north-west) corner, while array row 0 is south",
        }
    return doc


def grid_line(doc: dict[str, Any]) -> str:
    """One line on the grid for people."""
    ny, nx = doc["shape"]
    line = (f"grid: {ny} rows x {nx} columns, dx {doc['dx_m']:.6g} m, dy {doc['dy_m']:.6g} m, "
            "row 0 south, x east; cell [0, 0] at map (0, 0)")
    crs = doc["crs"]
    if crs:
        name = crs["crs"] if crs["crs"].startswith("EPSG") else crs["crs"].split('"')[1]
        line += (f" = ({crs['origin'][0]:.10g}, {crs['origin'][1]:.10g}) {crs['units']} in "
                 f"{name}")
    return line


def write_maps(scenario_path: Path, out: Path) -> list[Path]:
    """Write elevation.npy, slope_deg.npy, traversable.npy, grid.json, map.png and, for a
    scenario with a [team], scene.xml.

    The arrays use the ``file`` source's orientation: ``array[r, c]`` is the cell at
    ``y = r * dy``, ``x = c * dx``, with row 0 at the south edge (grid.json says dx, dy and,
    for a DEM, where that is in its CRS).

    Returns:
        The paths written.
    """
    import numpy as np

    from testbed.errors import TerrainError
    from testbed.plots import plot_map
    from testbed.scenario import MapSpec, load_map_spec
    from testbed.terrain import build_elevation
    from testbed.traversability import analyze
    from testbed.world import build_world

    spec = load_map_spec(scenario_path)
    world = None
    if isinstance(spec, MapSpec):  # terrain only: no team to place
        try:
            elevation = build_elevation(spec.terrain)
            tmap = analyze(elevation, spec.traversability.patch_half_width,
                           spec.traversability.max_slope_deg)
        except TerrainError as exc:  # named by its file, as build_world names it
            raise TerrainError(f"{scenario_path.name}: {exc}") from None
        initial = target = None
    else:
        world = build_world(spec)
        elevation, tmap = world.elevation, world.tmap
        initial, target = spec.team.initial, spec.team.target
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, arr in (("elevation", elevation.elevation), ("slope_deg", tmap.slope_deg),
                      ("traversable", tmap.traversable)):
        np.save(out / f"{name}.npy", arr)
        paths.append(out / f"{name}.npy")
    grid = grid_record(elevation)
    (out / "grid.json").write_text(json.dumps(grid, indent=2) + "\n")
    paths.append(out / "grid.json")
    paths.append(plot_map(elevation, tmap, out / "map.png", initial, target,
                          title=f"{spec.name}: {elevation.source}"))
    if world is not None:
        paths.append(world.to_xml(out))
    return paths


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.map", description=__doc__)
    parser.add_argument("scenario", type=path_arg,
                        help="scenario TOML file ([team] and [limits] may be left out: then "
                             "the terrain alone is analysed, and no scene.xml is written)")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory")
    args = parser.parse_args(argv)

    def body() -> int:
        prepare_out_dir(args.out)
        paths = write_maps(args.scenario, args.out)
        print(grid_line(json.loads((args.out / "grid.json").read_text())))
        for path in paths:
            print(path)
        if not any(p.name == "scene.xml" for p in paths):
            print("no [team] in the scenario: the terrain alone was analysed (no scene.xml)")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
