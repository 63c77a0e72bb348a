"""Maps: matplotlib set-up (Agg), robot colours, traversability drawings, and the map outputs of
``python -m testbed.map`` (arrays, grid.json, map.png, scene.xml, the prior's and rocks.csv)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
# a scenario name in a script the default font lacks still draws (as boxes), without a warning
# per glyph on stderr
warnings.filterwarnings("ignore", message=r"Glyph \d+ .* missing from font", category=UserWarning)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from testbed.terrain.elevation import ElevationMap  # noqa: E402
from testbed.terrain.traversability import TraversabilityMap  # noqa: E402

if TYPE_CHECKING:
    from testbed.sim.world import World
    from testbed.terrain.rocks import Rocks

ROBOT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan")
_TRAV_CMAP = ListedColormap(["0.35", "0.96"])  # obstacle dark grey, traversable near white
_HIDDEN_COLOUR = "#f4a582"  # obstacle cells of the truth that the prior map lacks
_ROCK_COLOUR = "#b2182b"  # outlines of the rocks missing from the prior map


def robot_colour(i: int) -> str:
    """The colour of robot i in every figure."""
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def map_extent(tmap: TraversabilityMap) -> tuple[float, float, float, float]:
    """imshow extent (cell edges) in [m] for a map whose cell centres start at 0."""
    ny, nx = tmap.traversable.shape
    return (-tmap.dx / 2, (nx - 0.5) * tmap.dx, -tmap.dy / 2, (ny - 0.5) * tmap.dy)


def draw_traversability(ax, tmap: TraversabilityMap) -> None:
    """Traversable (light) and non-traversable (dark) cells, x and y in [m]."""
    ax.imshow(tmap.traversable.astype(float), origin="lower", extent=map_extent(tmap),
              cmap=_TRAV_CMAP, vmin=0, vmax=1, interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")


def draw_hidden(ax, prior_tmap: TraversabilityMap, tmap: TraversabilityMap,
                unmapped: Rocks | None) -> None:
    """Over a drawing of the prior map: the truth's obstacle cells that the prior lacks (filled)
    and the unmapped rocks (circles of their diameter), each with a legend entry where there
    is one; x and y in [m]."""
    from matplotlib.collections import PatchCollection

    hidden = tmap.obstacles & ~prior_tmap.obstacles
    if hidden.any():
        ax.imshow(np.ma.masked_where(~hidden, hidden.astype(float)), origin="lower",
                  extent=map_extent(tmap), cmap=ListedColormap([_HIDDEN_COLOUR]), vmin=0,
                  vmax=1, interpolation="nearest")
        ax.fill([], [], color=_HIDDEN_COLOUR, label="obstacle off the prior map")
    if unmapped is not None and len(unmapped):
        circles = [plt.Circle((x, y), d / 2) for x, y, d in zip(
            unmapped.x, unmapped.y, unmapped.diameter, strict=True)]
        ax.add_collection(PatchCollection(circles, facecolor="none", edgecolor=_ROCK_COLOUR,
                                          linewidth=0.6, zorder=3), autolim=False)
        ax.plot([], [], ls="none", marker="o", mfc="none", mec=_ROCK_COLOUR,
                label=f"unmapped rock ({len(unmapped)})")


def draw_known(ax, world: World) -> None:
    """The map a world's team plans on (its prior: obstacles dark) and, where the truth
    differs, what only the ground has (`draw_hidden`); just `draw_traversability` of the
    truth where the prior is the truth."""
    draw_traversability(ax, world.prior_tmap)
    if world.prior_tmap is not world.tmap:
        draw_hidden(ax, world.prior_tmap, world.tmap, world.unmapped_rocks)


def plot_map(elevation: ElevationMap, tmap: TraversabilityMap, path: Path,
             initial: np.ndarray | None = None, target: np.ndarray | None = None,
             title: str = "",
             hidden: tuple[TraversabilityMap, Rocks | None] | None = None) -> Path:
    """Elevation, slope and traversability side by side, with starts and targets marked.

    With ``hidden`` (the truth's traversability map and the unmapped rocks), ``tmap`` is a
    prior map, and its traversability panel shows what only the truth has (`draw_hidden`).
    """
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2), constrained_layout=True)
    ext = map_extent(tmap)
    im = axes[0].imshow(elevation.elevation, origin="lower", extent=ext, cmap="terrain")
    fig.colorbar(im, ax=axes[0], label="elevation [m]", shrink=0.85)
    axes[0].set_title("elevation")
    slope = np.clip(tmap.slope_deg, 0, 4 * tmap.max_slope_deg)
    im = axes[1].imshow(slope, origin="lower", extent=ext, cmap="magma")
    fig.colorbar(im, ax=axes[1], label="slope [deg]", shrink=0.85)
    axes[1].set_title(f"plane-fit slope (L = {tmap.patch_half_width})")
    draw_traversability(axes[2], tmap)
    if hidden is not None:
        draw_hidden(axes[2], tmap, *hidden)
    frac = 100 * tmap.obstacles.mean()
    axes[2].set_title(f"traversability (slope < {tmap.max_slope_deg:g} deg; "
                      f"{frac:.1f}% obstacles)")
    for ax in axes:
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        if initial is not None and target is not None:
            ax.scatter(initial[:, 0], initial[:, 1], marker="o", s=18, c="tab:blue",
                       label="start", zorder=3)
            ax.scatter(target[:, 0], target[:, 1], marker="x", s=24, c="tab:red",
                       label="target", zorder=3)
    if initial is not None or axes[2].get_legend_handles_labels()[0]:
        axes[2].legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def grid_record(elevation: ElevationMap) -> dict[str, Any]:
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


def write_maps(name: str, elevation: ElevationMap, tmap: TraversabilityMap, out: Path,
               world: World | None = None) -> list[Path]:
    """Write elevation.npy, slope_deg.npy, traversable.npy, grid.json, map.png and, with a
    world (a scenario with a [team]), scene.xml.

    The arrays use the ``file`` source's orientation: ``array[r, c]`` is the cell at
    ``y = r * dy``, ``x = c * dx``, with row 0 at the south edge (grid.json says dx, dy and,
    for a DEM, where that is in its CRS).

    Returns:
        The paths written.
    """
    initial = target = None
    if world is not None:
        initial, target = world.scenario.team.initial, world.scenario.team.target
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, arr in (("elevation", elevation.elevation), ("slope_deg", tmap.slope_deg),
                      ("traversable", tmap.traversable)):
        np.save(out / f"{stem}.npy", arr)
        paths.append(out / f"{stem}.npy")
    grid = grid_record(elevation)
    (out / "grid.json").write_text(json.dumps(grid, indent=2) + "\n")
    paths.append(out / "grid.json")
    paths.append(plot_map(elevation, tmap, out / "map.png", initial, target,
                          title=f"{name}: {elevation.source}"))
    if world is not None:
        paths.append(world.to_xml(out))
    return paths


def write_prior_maps(name: str, tmap: TraversabilityMap, prior_elevation: ElevationMap,
                     prior_tmap: TraversabilityMap, out: Path, rocks: Rocks | None = None,
                     detect_m: float = 0.0, initial: np.ndarray | None = None,
                     target: np.ndarray | None = None) -> list[Path]:
    """Write a prior map beside its truth's (`write_maps`): prior_elevation.npy,
    prior_traversable.npy, prior_map.png (with what only the truth has) and, with rocks,
    rocks.csv (columns x, y, diameter, height in [m], and mapped: 1 for a rock on the prior).

    Args:
        name: The scenario's name (in the figure's title).
        tmap: The truth's traversability map.
        prior_elevation: The prior map, on the truth's grid.
        prior_tmap: Its traversability map.
        out: The output directory.
        rocks: Every rock on the truth, or None.
        detect_m: The smallest rock on the prior, in [m] (`RockFieldSpec.detect_m`).
        initial: (N, 2) robot starts in [m], or None.
        target: (N, 2) robot targets in [m], or None.

    Returns:
        The paths written.
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, arr in (("prior_elevation", prior_elevation.elevation),
                      ("prior_traversable", prior_tmap.traversable)):
        np.save(out / f"{stem}.npy", arr)
        paths.append(out / f"{stem}.npy")
    mapped = None if rocks is None else rocks.diameter >= detect_m
    unmapped = None if rocks is None else rocks.take(~mapped)
    paths.append(plot_map(prior_elevation, prior_tmap, out / "prior_map.png", initial, target,
                          f"{name}: prior map, {prior_elevation.source}", (tmap, unmapped)))
    if rocks is not None:
        rows = "".join(f"{x:.6f},{y:.6f},{d:.6f},{h:.6f},{int(m)}\n" for x, y, d, h, m in zip(
            rocks.x, rocks.y, rocks.diameter, rocks.height, mapped, strict=True))
        (out / "rocks.csv").write_text("x,y,diameter,height,mapped\n" + rows)
        paths.append(out / "rocks.csv")
    return paths
