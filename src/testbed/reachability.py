"""Scenario sanity checks on the traversability map: clearance, solvability, non-triviality."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.csgraph import dijkstra

from testbed.world import World, object_vertices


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
            drives such a path; ``inf`` where some robot has none, NaN where the map has more
            than ``max_cells`` cells (not computed: the graph would take gigabytes).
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
    if clear.size <= max_cells:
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
