"""The paper's figures for one episode (Section 4), the testing-environment figure and the
training curve."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from testbed.episodes.result import EpisodeResult
from testbed.results.maps import draw_known, draw_traversability, plt, robot_colour
from testbed.sim.world import World

if TYPE_CHECKING:
    from testbed.training.ga.config import GAResult

_OUTLINE_EVERY_S = 10.0  # the object's outline is drawn at this interval [s]
_HIGHLIGHT = "red"  # colour of the robot 1 - robot N edge, as in the paper


def _save(fig, path: Path, dpi: int = 120) -> Path:
    """Write a figure as PNG and free it."""
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _outline_order(world: World) -> np.ndarray:
    """Robot indices in angular order around the object centre (its outline)."""
    off = world.layout.offsets
    return np.argsort(np.arctan2(off[:, 1], off[:, 0]))


def _draw_team(ax, xy: np.ndarray, order: np.ndarray, alpha: float = 1.0,
               lw: float = 0.8) -> None:
    """The object's outline through the robots, with the robot 1 - robot N edge highlighted."""
    ring = np.append(order, order[0])
    ax.plot(xy[ring, 0], xy[ring, 1], color="0.15", lw=lw, alpha=alpha, zorder=4)
    n = xy.shape[0]
    ax.plot(xy[[0, n - 1], 0], xy[[0, n - 1], 1], color=_HIGHLIGHT, lw=lw * 2.2, alpha=alpha,
            zorder=5)


_ZOOM_BELOW = 0.5  # frame the team's region when it spans less than this share of the map
_MARGIN_SHARE = 0.15  # margin around the team's region, as a share of its size [-]
_MARGIN_MIN_M = 10.0  # and at least this [m] (or 3 cells)


def team_region(world: World, xy: np.ndarray) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) around where the team drove and its starts and targets, with a
    margin, when that is much smaller than the map (a DEM window of kilometres); else None."""
    sc = world.scenario
    pts = np.concatenate([xy.reshape(-1, 2), sc.team.initial, sc.team.target])
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    cell = max(world.tmap.dx, world.tmap.dy)
    pad = max(_MARGIN_MIN_M, 3 * cell, _MARGIN_SHARE * float((hi - lo).max()))
    lo, hi = lo - pad, hi + pad
    extent = np.array(world.elevation.extent)
    if ((hi - lo) >= _ZOOM_BELOW * extent).all():
        return None
    side = float((hi - lo).max())  # a square view, centred on the region ...
    centre = (lo + hi) / 2
    half = side / 2  # ... and moved inside the map where it fits
    edge = -np.array([world.tmap.dx, world.tmap.dy]) / 2
    for k in range(2):
        if side <= extent[k] - 2 * edge[k]:
            centre[k] = np.clip(centre[k], edge[k] + half, extent[k] - edge[k] - half)
    return (centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half)


def _overview(ax, world: World, region: tuple[float, float, float, float]) -> None:
    """The whole map beside the main axes, with the framed region outlined in red."""
    draw_known(ax, world)
    x0, x1, y0, y1 = region
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="red", lw=1.5))
    ax.set_title("whole map (red: the view)", fontsize=8)
    ax.tick_params(labelsize=7)


def trajectory_figure(result: EpisodeResult, world: World, path: Path) -> Path:
    """2-D trajectories of every robot on the traversability map (paper Figs. 6a-10a).

    On a map much larger than where the team drove, the figure frames that region (with a
    margin) and shows the whole map in an inset. The obstacles drawn are the prior map's (the
    one the team plans on); where the ground truth differs, its obstacle cells that the prior
    lacks and its unmapped rocks are drawn in their own colours (`maps.draw_known`).
    """
    sc = world.scenario
    region = team_region(world, result.robot_pos[..., :2])
    if region is None:
        fig, ax = plt.subplots(figsize=(7.2, 6.6), constrained_layout=True)
    else:
        fig, (ax, whole) = plt.subplots(1, 2, figsize=(10.0, 6.6), constrained_layout=True,
                                        width_ratios=[3, 1.2])
        _overview(whole, world, region)
    draw_known(ax, world)
    order = _outline_order(world)
    xy = result.robot_pos[..., :2]
    dt = float(result.t[1] - result.t[0]) if result.t.size > 1 else 1.0
    every = max(1, int(round(_OUTLINE_EVERY_S / dt)))
    for k in range(0, len(result.t), every):
        _draw_team(ax, xy[k], order, alpha=0.55)
    _draw_team(ax, xy[-1], order, lw=1.1)
    for i in range(world.n_robots):
        ax.plot(xy[:, i, 0], xy[:, i, 1], color=robot_colour(i), lw=1.3, label=f"robot {i + 1}")
    ax.scatter(sc.team.initial[:, 0], sc.team.initial[:, 1], marker="o", facecolor="none",
               edgecolor="k", s=40, zorder=6, label="start")
    ax.scatter(sc.team.target[:, 0], sc.team.target[:, 1], marker="*", color="gold",
               edgecolor="k", s=90, zorder=6, label="target")
    ax.plot([], [], color=_HIGHLIGHT, lw=2, label=f"edge robot 1 - robot {world.n_robots}")
    ax.plot([], [], color="0.15", lw=0.8, label=f"object every {_OUTLINE_EVERY_S:g} s")
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    if region is not None:
        ax.set_xlim(region[0], region[1])
        ax.set_ylim(region[2], region[3])
    ax.set_title(f"{sc.name}: trajectories ({result.reason}, t = {result.time_s:.1f} s)")
    return _save(fig, path)


def positions_figure(result: EpisodeResult, world: World, path: Path) -> Path:
    """Initial and final positions with the tolerance circles (paper Figs. 6b-10b)."""
    sc = world.scenario
    tol = sc.limits.target_tolerance_m
    order = _outline_order(world)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2), constrained_layout=True)
    for ax, k, title, ref in ((axes[0], 0, "initial", sc.team.initial),
                              (axes[1], -1, "final", sc.team.target)):
        xy = result.robot_pos[k, :, :2]
        _draw_team(ax, xy, order, lw=1.2)
        for i in range(world.n_robots):
            ax.scatter(*xy[i], color=robot_colour(i), s=50, zorder=6, label=f"robot {i + 1}")
        if k == -1:
            for i, (tx, ty) in enumerate(ref):
                ax.add_patch(plt.Circle((tx, ty), tol, fill=False, ls="--",
                                        color=robot_colour(i), lw=1.2))
            ax.scatter(ref[:, 0], ref[:, 1], marker="+", color="k", s=40, zorder=7,
                       label=f"target ({tol:g} m tolerance)")
        else:
            ax.scatter(ref[:, 0], ref[:, 1], marker="+", color="k", s=40, zorder=7,
                       label="listed start")
        centre = ref.mean(axis=0)
        half = 0.5 * float(np.ptp(ref, axis=0).max()) + 1.0
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{sc.name}: {title} positions")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def obstacle_distance_figure(result: EpisodeResult, world: World, path: Path) -> Path:
    """Each robot's distance to its nearest obstacle over time (paper Figs. 7a-11a)."""
    sc = world.scenario
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    for i in range(world.n_robots):
        ax.plot(result.t, result.obstacle_distance[:, i], color=robot_colour(i),
                label=f"robot {i + 1}")
    thr = sc.limits.collision_threshold_m
    ax.axhline(thr, color="red", ls="--", label=f"collision threshold ({thr:g} m)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to nearest obstacle [m]")
    ax.set_ylim(bottom=0)
    if not np.isfinite(result.obstacle_distance).any():
        ax.text(0.5, 0.5, "no obstacles on the map", transform=ax.transAxes, ha="center")
        ax.set_xlim(0.0, max(float(result.time_s), 1.0))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{sc.name}: nearest-obstacle distance")
    return _save(fig, path)


def attitude_figure(result: EpisodeResult, world: World, path: Path) -> Path:
    """The object's roll, pitch and yaw over time, measured on the simulated body."""
    sc = world.scenario
    rpy = np.degrees(result.rpy)
    limit = sc.limits.max_tilt_deg
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.4), sharex=True, constrained_layout=True)
    for ax, j, name in zip(axes, range(3), ("roll phi", "pitch theta", "yaw psi"), strict=True):
        ax.plot(result.t, rpy[:, j], color="k", lw=1.2)
        if j < 2:
            ax.axhspan(-limit, limit, color="tab:green", alpha=0.12,
                       label=f"+/-{limit:g} deg limit")
            ax.axhline(limit, color="tab:green", lw=0.8)
            ax.axhline(-limit, color="tab:green", lw=0.8)
            ax.legend(fontsize=8, loc="upper right")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{sc.name}: object attitude (3-2-1 Euler, {result.physics})")
    return _save(fig, path)


def terrain_figure(world: World, path: Path) -> Path:
    """3-D elevation and the traversability map (the paper's testing-environment figure)."""
    e, t = world.elevation, world.tmap
    fig = plt.figure(figsize=(13, 5.6), constrained_layout=True)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ny, nx = e.shape
    step = max(1, max(ny, nx) // 120)
    y, x = np.meshgrid(np.arange(0, ny, step) * e.dy, np.arange(0, nx, step) * e.dx,
                       indexing="ij")
    z = e.elevation[::step, ::step]
    surf = ax3.plot_surface(x, y, z, cmap="terrain", linewidth=0, antialiased=True)
    fig.colorbar(surf, ax=ax3, shrink=0.6, label="elevation [m]")
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("elevation map")
    ax2 = fig.add_subplot(1, 2, 2)
    if world.prior_tmap is t:
        draw_traversability(ax2, t)
        ax2.set_title(f"traversability map: dark = slope >= {t.max_slope_deg:g} deg "
                      f"({100 * t.obstacles.mean():.1f}%)")
    else:  # the prior's obstacles, and what only the ground has
        draw_known(ax2, world)
        if ax2.get_legend_handles_labels()[0]:
            ax2.legend(loc="upper left", fontsize=8)
        ax2.set_title(f"prior map: dark = slope >= {t.max_slope_deg:g} deg "
                      f"({100 * world.prior_tmap.obstacles.mean():.1f}%; ground truth "
                      f"{100 * t.obstacles.mean():.1f}%)")
    return _save(fig, path, dpi=110)


def episode_figures(result: EpisodeResult, world: World, out: Path) -> list[Path]:
    """All per-episode figures as PNG files in out/."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        trajectory_figure(result, world, out / "trajectory.png"),
        positions_figure(result, world, out / "positions.png"),
        obstacle_distance_figure(result, world, out / "obstacle_distance.png"),
        attitude_figure(result, world, out / "attitude.png"),
    ]


def training_curve(result: GAResult, path: Path) -> Path:
    """The training curve: best and mean fitness per generation (written atomically)."""
    gens = [r.generation for r in result.history]
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    ax.plot(gens, [r.best_fitness for r in result.history], label="best", color="tab:blue")
    ax.plot(gens, [r.mean_fitness for r in result.history], label="mean", color="tab:orange",
            alpha=0.7)
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (total path length + penalties) [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(f"training: best {result.best_evaluation.fitness:.2f} m "
                 f"(stopped: {result.stopped_because})")
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=120, format="png")
    os.replace(tmp, path)  # atomic, like every other file of a run
    plt.close(fig)
    return path
