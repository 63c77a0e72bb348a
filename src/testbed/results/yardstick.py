"""The benchmark's yardstick: the plan every controller's path is measured against."""

from __future__ import annotations

import math

import numpy as np

from testbed.planning.guide import world_planner
from testbed.planning.lattice import Plan
from testbed.sim.world import World

YARDSTICK_TILT_MARGIN_DEG = 0.5  # the yardstick keeps the static tilt this far below the limit


def plan_for(world: World, spacing_m: float = 1.0, headings: int = 32, prior: bool = False,
             on_feet: bool = False, clearance_m: float | None = None) -> Plan | None:
    """The yardstick plan of a world's scenario, or None where there is none: made on the
    ground truth (where the team plans on a prior map, an oracle that knows every rock), every
    robot more than the collision threshold from obstacles and the map's edge, and the object's
    static tilt below the limit less YARDSTICK_TILT_MARGIN_DEG wherever the map allows
    (`testbed.planning.guide.world_planner`), so that the shortest path that meets every
    limit is what a path is measured against. With ``prior``, the same plan made on the map
    the team knows instead (blind to the unmapped rocks: the planner-prior row's); with
    ``on_feet``, the tilt weighed on the heights the robots' feet rest at (`world_planner`;
    the benchmark's yardstick weighs it on the bilinear ones); with ``clearance_m``, every
    robot more than that from obstacles instead of the threshold (`way_slack`)."""
    thr = world.scenario.limits.collision_threshold_m
    planner = world_planner(world, thr if clearance_m is None else clearance_m, spacing_m,
                            headings, tilt_margin_deg=YARDSTICK_TILT_MARGIN_DEG,
                            truth=not prior, on_feet=on_feet)
    return planner.plan(world.layout.start, world.layout.goal)


def lattices(spacing_m: float, headings: int) -> tuple[tuple[float, int], ...]:
    """The lattices (spacing [m], headings) the yardstick tries, in order: the one asked for,
    then one of half its spacing and twice its headings (a narrow way the coarser misses)."""
    return ((spacing_m, headings), (spacing_m / 2, 2 * headings))


def yardstick(world: World, spacing_m: float = 1.0, headings: int = 32, on_feet: bool = False
              ) -> tuple[Plan | None, float | None]:
    """The benchmark's yardstick plan (`plan_for`) and the lattice spacing it was made on:
    where the lattice has no plan, the plan on one of half the spacing and twice the headings
    (a narrow way the coarser lattice misses); (None, None) where neither has one, a map with
    no way for the team at all as far as the planner can tell."""
    for spacing, turns in lattices(spacing_m, headings):
        plan = plan_for(world, spacing, turns, on_feet=on_feet)
        if plan is not None:
            return plan, spacing
    return None, None


WAY_RUNGS_M = (0.02, 0.05, 0.1, 0.2)  # the slacks over the threshold `way_slack` tries [m]


def way_slack(world: World, plan_spacing_m: float | None, spacing_m: float = 1.0,
              headings: int = 32) -> float | None:
    """How much room the widest way of a world's truth leaves, as far as the yardstick's
    lattices can tell (a lower bound: a finer lattice still may find a wider way): the largest
    of WAY_RUNGS_M (tried in order, up to the first without) at which `plan_for`, asking every
    robot to keep the collision threshold plus it from obstacles, still finds a plan. Each rung
    is tried as the yardstick tries a map (`lattices`): on the lattice its plan was made on
    (``plan_spacing_m``, as `yardstick` gives it for its ``spacing_m`` and ``headings``), then
    where that has none on the finer one, where the later rungs stay (a wider way the coarse
    lattice misses). 0.0 where no lattice has a plan at the first rung (every way passes
    within that of the threshold, so a team must track its path to within it all along); None
    where the yardstick has no plan (``plan_spacing_m`` None). A plan at a larger clearance is
    a way at every smaller one too, so the rungs stop at the first that fails. It measures the
    map, not the yardstick's plan: the shortest way may graze an obstacle where a wider way a
    little longer exists."""
    if plan_spacing_m is None:
        return None
    thr = world.scenario.limits.collision_threshold_m
    ladder = lattices(spacing_m, headings)
    i = [s for s, _ in ladder].index(plan_spacing_m)
    room = 0.0
    for rung in WAY_RUNGS_M:
        while i < len(ladder) and plan_for(world, *ladder[i], clearance_m=thr + rung) is None:
            i += 1  # no way at this rung here: the finer lattice, for this rung and the rest
        if i == len(ladder):
            break
        room = rung
    return room


def rigid_ratio(world: World) -> float:
    """The yardstick plan's total robot path over the straight lines' (inf without a plan):
    the rigid team's shortest collision-free detour, as the test map's criterion reads it."""
    plan = plan_for(world)
    straight = float(np.linalg.norm(world.scenario.team.target - world.start_positions(),
                                    axis=1).sum())
    return plan.length_m / straight if plan is not None else math.inf
