"""The benchmark's yardstick: the plan every controller's path is measured against."""

from __future__ import annotations

import math

import numpy as np

from testbed.planning.guide import world_planner
from testbed.planning.lattice import Plan
from testbed.sim.world import World

YARDSTICK_TILT_MARGIN_DEG = 0.5  # the yardstick keeps the static tilt this far below the limit


def plan_for(world: World, spacing_m: float = 1.0, headings: int = 32, prior: bool = False,
             on_feet: bool = False) -> Plan | None:
    """The yardstick plan of a world's scenario, or None where there is none: made on the
    ground truth (where the team plans on a prior map, an oracle that knows every rock), every
    robot more than the collision threshold from obstacles and the map's edge, and the object's
    static tilt below the limit less YARDSTICK_TILT_MARGIN_DEG wherever the map allows
    (`testbed.planning.guide.world_planner`), so that the shortest path that meets every
    limit is what a path is measured against. With ``prior``, the same plan made on the map
    the team knows instead (blind to the unmapped rocks: the planner-prior row's); with
    ``on_feet``, the tilt weighed on the heights the robots' feet rest at (`world_planner`;
    the benchmark's yardstick weighs it on the bilinear ones)."""
    planner = world_planner(world, world.scenario.limits.collision_threshold_m, spacing_m,
                            headings, tilt_margin_deg=YARDSTICK_TILT_MARGIN_DEG,
                            truth=not prior, on_feet=on_feet)
    return planner.plan(world.layout.start, world.layout.goal)


def yardstick(world: World, spacing_m: float = 1.0, headings: int = 32, on_feet: bool = False
              ) -> tuple[Plan | None, float | None]:
    """The benchmark's yardstick plan (`plan_for`) and the lattice spacing it was made on:
    where the lattice has no plan, the plan on one of half the spacing and twice the headings
    (a narrow way the coarser lattice misses); (None, None) where neither has one, a map with
    no way for the team at all as far as the planner can tell."""
    for spacing, turns in ((spacing_m, headings), (spacing_m / 2, 2 * headings)):
        plan = plan_for(world, spacing, turns, on_feet=on_feet)
        if plan is not None:
            return plan, spacing
    return None, None


def rigid_ratio(world: World) -> float:
    """The yardstick plan's total robot path over the straight lines' (inf without a plan):
    the rigid team's shortest collision-free detour, as the test map's criterion reads it."""
    plan = plan_for(world)
    straight = float(np.linalg.norm(world.scenario.team.target - world.start_positions(),
                                    axis=1).sum())
    return plan.length_m / straight if plan is not None else math.inf
