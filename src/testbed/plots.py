"""Figures: traversability maps (more in later modules); PNG via matplotlib's Agg backend."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
# a scenario name in a script the default font lacks still draws (as boxes), without a warning
# per glyph on stderr
warnings.filterwarnings("ignore", message=r"Glyph \d+ .* missing from font", category=UserWarning)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from testbed.terrain import ElevationMap  # noqa: E402
from testbed.traversability import TraversabilityMap  # noqa: E402

ROBOT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan")
_TRAV_CMAP = ListedColormap(["0.35", "0.96"])  # obstacle dark grey, traversable near white


def robot_colour(i: int) -> str:
    """The colour of robot i in every figure."""
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def map_extent(tmap: TraversabilityMap) -> tuple[float, float, float, float]:
    """imshow extent (cell edges) in [m] for a map whose cell centres start at 0."""
    ny, nx = tmap.traversable.shape
    return (-tmap.dx / 2, (nx - 0.5) * tmap.dx, -tmap.dy / 2, (ny - 0.5) * tmap.dy)


def draw_traversability(ax, tmap: TraversabilityMap) -> None:  # noqa: ANN001 - matplotlib Axes
    """Traversable (light) and non-traversable (dark) cells, x and y in [m]."""
    ax.imshow(tmap.traversable.astype(float), origin="lower", extent=map_extent(tmap),
              cmap=_TRAV_CMAP, vmin=0, vmax=1, interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")


def plot_map(elevation: ElevationMap, tmap: TraversabilityMap, path: Path,
             initial: np.ndarray | None = None, target: np.ndarray | None = None,
             title: str = "") -> Path:
    """Elevation, slope and traversability side by side, with starts and targets marked."""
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
    if initial is not None:
        axes[2].legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
