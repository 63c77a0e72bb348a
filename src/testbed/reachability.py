"""Scenario sanity checks on the traversability map: clearance, solvability, non-triviality."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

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
    """

    start_clearance_m: float
    goal_clearance_m: float
    straight_min_distance_m: float
    corridor_exists: bool

    def straight_line_blocked(self, threshold_m: float) -> bool:
        """Whether driving straight would bring some robot within the threshold."""
        return self.straight_min_distance_m <= threshold_m


def check_scenario_map(world: World, samples_per_m: float = 4.0) -> ScenarioCheck:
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
    return ScenarioCheck(
        start_clearance_m=float(d_start.min()),
        goal_clearance_m=float(d_goal.min()),
        straight_min_distance_m=float(d_line.min()),
        corridor_exists=bool(a != 0 and a == b),
    )
