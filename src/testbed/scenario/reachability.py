"""Scenario sanity checks on the traversability map: clearance, solvability, non-triviality."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.csgraph import dijkstra

from testbed.sim.layout import Pose2D, object_vertices
from testbed.sim.world import World
from testbed.terrain.nearest import NearestObstacle


@dataclass(frozen=True)
class ScenarioCheck:
    """What the map says about a scenario.

    Attributes:
        start_clearance_m: Smallest robot-to-obstacle distance at the start, in [m].
        goal_clearance_m: Smallest robot-to-obstacle distance at the targets, in [m].
        straight_min_distance_m: Smallest obstacle distance along the robots' straight
            start-to-target segments, in [m].
        corridor_exists: A path for the team's centre exists on which a disc of radius
            (object circumradius + collision threshold) meets no obstacle: the team can get
            through at any orientation with every robot clear of the collision threshold.
        shortest_ratio: Sum over robots of each robot's shortest path that keeps the
            collision threshold to obstacles, over the straight-line sum (see
            :func:`geodesic_lengths`). No controller can beat it by more than that estimate's
            error (at most 1.3% plus cell rounding), since every robot of a collision-free run
            drives such a path; ``inf`` where some robot has none, NaN where it is not
            computed: the map has more than ``max_cells`` cells (the graph would take
            gigabytes), or its cells are too coarse for the paths (:func:`grid_fine_enough`).
    """

    start_clearance_m: float
    goal_clearance_m: float
    straight_min_distance_m: float
    corridor_exists: bool
    shortest_ratio: float

    def straight_line_blocked(self, threshold_m: float) -> bool:
        """Whether driving straight would bring some robot within the threshold."""
        return self.straight_min_distance_m <= threshold_m


# Grid moves (dr, dc) with coprime steps up to 3: 32 directions, at most 18.4 deg apart, so a
# grid path is longer than the straight segment it follows by at most 1/cos(9.2 deg) = 1.3%.
_MOVES = tuple((dr, dc) for dr in range(0, 4) for dc in range(-3, 4)
               if math.gcd(dr, abs(dc)) == 1 and (dr > 0 or dc > 0))


def geodesic_lengths(free: np.ndarray, dx: float, dy: float, sources: np.ndarray,
                     targets: np.ndarray) -> np.ndarray:
    """Shortest path length in [m] from each source to its target through free cells.

    ``free[r, c]`` is the cell at y = r*dy, x = c*dx. Paths run on the 32-neighbour grid
    graph (every cell a move passes through must be free), so a length is an estimate of the
    Euclidean shortest path that is high by at most 1.3% plus the rounding of the free set to
    cells. A point off the map or in a blocked cell, or a target out of reach, gives ``inf``.
    """
    free = np.asarray(free, dtype=bool)
    ny, nx = free.shape
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    rows, cols, weights = [], [], []
    for dr, dc in _MOVES:
        r0, r1 = 0, ny - dr
        c0, c1 = max(0, -dc), nx - max(0, dc)
        if r1 <= r0 or c1 <= c0:
            continue
        ok = np.ones((r1 - r0, c1 - c0), dtype=bool)
        n = 2 * max(dr, abs(dc))
        for k in range(n + 1):  # every cell the segment crosses, sampled twice per cell
            rr, cc = round(k * dr / n), round(k * dc / n)
            ok &= free[r0 + rr:r1 + rr, c0 + cc:c1 + cc]
        a = index[r0:r1, c0:c1][ok]
        b = index[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok]
        w = np.full(a.size, math.hypot(dr * dy, dc * dx))
        rows += [a, b]
        cols += [b, a]
        weights += [w, w]
    m = int(free.sum())
    graph = sparse.csr_matrix((np.concatenate(weights), (np.concatenate(rows),
                                                          np.concatenate(cols))), shape=(m, m))

    def node(p: np.ndarray) -> int:
        r, c = int(round(p[1] / dy)), int(round(p[0] / dx))
        return int(index[r, c]) if 0 <= r < ny and 0 <= c < nx else -1

    out = np.full(len(sources), np.inf)
    for i, (s, t) in enumerate(zip(np.asarray(sources), np.asarray(targets), strict=True)):
        a, b = node(s), node(t)
        if a >= 0 and b >= 0:
            out[i] = float(dijkstra(graph, indices=a, min_only=True)[b])
    return out


def check_scenario_map(world: World, samples_per_m: float = 4.0,
                       max_cells: int = 1_000_000) -> ScenarioCheck:
    """Measure clearance, straight-line blockage and solvability of a world's scenario."""
    sc = world.scenario
    start, goal = sc.team.initial, sc.team.target
    _, d_start = world.nearest.query(start)
    _, d_goal = world.nearest.query(goal)
    longest = float(np.max(np.linalg.norm(goal - start, axis=1)))
    s = np.linspace(0.0, 1.0, max(2, int(math.ceil(longest * samples_per_m)) + 1))
    pts = start[None, :, :] + s[:, None, None] * (goal - start)[None, :, :]
    _, d_line = world.nearest.query(pts)

    radius = float(np.max(np.linalg.norm(object_vertices(sc), axis=1)))
    radius += sc.limits.collision_threshold_m
    tmap = world.tmap
    dist = ndimage.distance_transform_edt(tmap.traversable, sampling=(tmap.dy, tmap.dx))
    free = dist > radius
    labels, _ = ndimage.label(free, structure=np.ones((3, 3)))
    ny, nx = free.shape

    def label_at(x: float, y: float) -> int:
        r = int(np.clip(round(y / tmap.dy), 0, ny - 1))
        c = int(np.clip(round(x / tmap.dx), 0, nx - 1))
        return int(labels[r, c])

    a = label_at(world.layout.start.x, world.layout.start.y)
    b = label_at(world.layout.goal.x, world.layout.goal.y)
    clear = dist > sc.limits.collision_threshold_m
    straight = float(np.linalg.norm(goal - start, axis=1).sum())
    if clear.size <= max_cells and grid_fine_enough(tmap.dx, tmap.dy, start, goal):
        ratio = float(geodesic_lengths(clear, tmap.dx, tmap.dy, start, goal).sum() / straight)
    else:
        ratio = math.nan
    return ScenarioCheck(
        start_clearance_m=float(d_start.min()),
        goal_clearance_m=float(d_goal.min()),
        straight_min_distance_m=float(d_line.min()),
        corridor_exists=bool(a != 0 and a == b),
        shortest_ratio=ratio,
    )


def grid_fine_enough(dx: float, dy: float, start: np.ndarray, goal: np.ndarray,
                     share: float = 0.1) -> bool:
    """Whether grid paths between the points mean anything: every robot's straight path is
    at least 1 / ``share`` cells long (a grid path's ends snap to cell centres, which costs
    up to a cell; on a coarse DEM that is more than the whole detour)."""
    shortest = float(np.linalg.norm(np.asarray(goal) - np.asarray(start), axis=1).min())
    return shortest > 0.0 and max(dx, dy) <= share * shortest


def _symmetry_order(offsets: np.ndarray, tol_m: float = 1e-6) -> int:
    """The largest k such that turning the points by 2 pi / k about their mean maps the set
    onto itself (4 for a square team, 2 for a rectangle, 1 for no symmetry)."""
    rel = offsets - offsets.mean(axis=0)
    for k in range(len(rel), 1, -1):
        turned = Pose2D(0.0, 0.0, 2.0 * math.pi / k).apply(rel)
        gaps = np.linalg.norm(turned[:, None, :] - rel[None, :, :], axis=-1)
        if (gaps.min(axis=1) < tol_m).all():
            return k
    return 1


def team_clearance_ratios(nearest: NearestObstacle, extent_m: tuple[float, float],
                          offsets: np.ndarray, start: np.ndarray, goal: np.ndarray,
                          clearances_m: Sequence[float], spacing_m: float = 0.25,
                          yaw_step_deg: float = 1.5, max_points: int = 4_000_000
                          ) -> np.ndarray:
    """Lower-bound estimates of a rigid team's path ratio, one per clearance.

    A team whose robots sit at ``offsets`` (N, 2) on a rigid object drives from the robot
    positions ``start`` (N, 2) to ``goal`` (N, 2) and keeps every robot more than the
    clearance from every obstacle. The sum of its robots' path lengths is at least N times
    the path length of the robots' mean (the mean of N velocities is no longer than the
    mean of their lengths), and that mean can only pass points where some yaw of the object
    keeps every robot clear. The estimate is N times the grid geodesic (see
    :func:`geodesic_lengths`) of the robots' mean through that set, over the straight-line
    sum. Unlike the per-robot geodesics of :func:`check_scenario_map`, it knows that the
    robots are bolted together, so it sees gaps too narrow for the object.

    It is an estimate, not a strict bound: the set is sampled on a ``spacing_m`` grid and at
    yaws ``yaw_step_deg`` apart (over the team's rotational symmetry), so a gap that the
    team clears by less than about the grid's half diagonal may read as closed, and the
    geodesic is high by up to 1.3%. ``inf`` where no path exists at that clearance.

    Args:
        nearest: The map's nearest-obstacle look-up (the one that sensing uses).
        extent_m: Map extent (x, y) in [m]; the robots' mean stays on it.
        offsets: (N, 2) robot positions in the object frame in [m].
        start: (N, 2) robot start positions in [m].
        goal: (N, 2) robot target positions in [m].
        clearances_m: Clearances to evaluate, in [m].
        spacing_m: Grid spacing of the robots' mean, in [m].
        yaw_step_deg: Yaw sampling, in [deg].
        max_points: Largest grid to search.

    Returns:
        (len(clearances_m),) ratios.

    Raises:
        ValueError: For a non-positive spacing or yaw step, or a grid of more than
            ``max_points`` points.
    """
    offsets, start, goal = (np.asarray(a, dtype=float) for a in (offsets, start, goal))
    if spacing_m <= 0.0 or yaw_step_deg <= 0.0:
        raise ValueError("spacing_m and yaw_step_deg must be positive")
    rel = offsets - offsets.mean(axis=0)
    xs = np.arange(0.0, extent_m[0] + 1e-9, spacing_m)
    ys = np.arange(0.0, extent_m[1] + 1e-9, spacing_m)
    if xs.size * ys.size > max_points:
        raise ValueError(f"a {xs.size} x {ys.size} grid is too large to search (at most "
                         f"{max_points:,} points): use a larger spacing")
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    span = 360.0 / _symmetry_order(offsets)
    best = np.zeros(grid.shape[0])  # over yaws, the largest smallest robot clearance
    for deg in np.arange(0.0, span, yaw_step_deg):
        arm = Pose2D(0.0, 0.0, math.radians(deg)).apply(rel)
        _, dist = nearest.query(grid[:, None, :] + arm[None, :, :])
        np.maximum(best, dist.min(axis=1), out=best)
    best = best.reshape(ys.size, xs.size)
    n = len(rel)
    straight = float(np.linalg.norm(goal - start, axis=1).sum())
    a, b = start.mean(axis=0)[None], goal.mean(axis=0)[None]
    return np.array([n * geodesic_lengths(best > c, spacing_m, spacing_m, a, b)[0] / straight
                     for c in clearances_m])


def world_clearance_ratios(world: World, clearances_m: Sequence[float],
                           spacing_m: float = 0.25) -> np.ndarray:
    """:func:`team_clearance_ratios` for a world's scenario (its map, team and poses)."""
    sc = world.scenario
    return team_clearance_ratios(world.nearest, world.elevation.extent, world.layout.offsets,
                                 sc.team.initial, sc.team.target, clearances_m,
                                 spacing_m=spacing_m)
