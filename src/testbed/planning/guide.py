"""The guided GFS's plan: the team's path with a safety margin, as every robot computes it.

A guided controller file names its `Guidance`; every robot of the team runs the same
deterministic planner (`testbed.planning.lattice`) on the same map and task, so each holds the
same plan without a message. The plan keeps every robot beyond the collision threshold, and
``margin_m`` beyond it where the map allows: moves inside that band cost more the deeper they
reach, so the plan enters the band only where it must (a narrow gap, a start or goal in a
narrow place), and there as shallowly as it can. With ``tilt_margin_deg``, the plan likewise
keeps the object's static tilt below the scenario's limit less that margin where it can
(`LatticePlanner`'s tilt settings). Where there is no plan at all, each robot's path is the
straight line to its target (it is then a reactive GFS). Plans are computed once per world.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from testbed.errors import finite_number
from testbed.planning import store
from testbed.planning.lattice import LatticePlanner, Plan
from testbed.terrain.contact import RestSurface

if TYPE_CHECKING:
    from testbed.sim.world import World
    from testbed.terrain.elevation import ElevationMap
    from testbed.terrain.traversability import TraversabilityMap


@dataclass(frozen=True)
class Guidance:
    """How a guided GFS plans and steers.

    Attributes:
        margin_m: Wanted clearance beyond the collision threshold along the plan, in [m].
        margin_weight: A move at the threshold costs 1 + this times its travel (less, the
            farther from the threshold; see `LatticePlanner`'s ``soft_weight``).
        lookahead_m: How far ahead along its path a robot's FIS1 target is, in [m].
        lookahead_clearance_m: Nearer than this to the obstacle it senses, a robot's
            look-ahead shrinks in proportion (``lookahead_m * d_o / lookahead_clearance_m``),
            so that it tracks its path more tightly in a narrow place, in [m]; 0 (the
            default): the same look-ahead everywhere.
        heed_below_plan_m: With a number s, a robot's FIS2 ignores an obstacle that its plan
            already passes: one no nearer than the robot's own path keeps at its place, less
            s (`testbed.control.guided`), in [m]; None (the default): FIS2 heeds every
            obstacle. A trained file sets 0.05 (`testbed.training.steering`).
        heed_within_m: With a number, a robot's FIS2 heeds only an obstacle nearer than
            this, in [m] (the plan keeps the collision threshold plus ``margin_m`` where it
            can, so farther obstacles need no push); None (the default): no such bound.
        lookahead_on_plan: Measure the look-ahead along the plan (the farthest-travelling
            robot's distance, the same for every robot), so that where the team turns every
            robot aims at its vertex of the same future pose; False (the default): along
            each robot's own path. A trained file sets it (`testbed.training.steering`).
        rigid: Every robot drives its own vertex of one rigid motion of the object, FIS1
            steering the object to its look-ahead pose on the plan, FIS2 each robot's own
            obstacle (`testbed.control.rigid`); False (the default): every robot steers its
            FIS1 to its own look-ahead point (`testbed.control.guided`).
        tangent_aim: With ``rigid``, the object aims ``lookahead_m`` along its plan's
            tangent at its foot on the plan (the nearest point), so that it keeps to a curve
            and comes back to its path from beside it; False (the default): at the plan's
            pose ``lookahead_m`` on, whose chord cuts a curve of radius r by about
            ``lookahead_m ** 2 / (2 r)``.
        barrier_rate: With ``share_avoidance`` and a rate > 0 [1/s], the robots also share
            their obstacles' bearings and room (the obstacle distance less the collision
            threshold and ``barrier_margin_m``), and the team's rigid motion closes on no
            robot's obstacle faster than this rate times its room (a control barrier
            function, `testbed.control.barrier`); 0 (the default): no such filter.
        barrier_margin_m: The room the barrier leaves a robot short of the collision
            threshold, in [m].
        spacing_m: The planner's lattice spacing, in [m].
        headings: The planner's yaws over a whole turn.
        tilt_margin_deg: The plan keeps the object's static tilt below the scenario's
            ``max_tilt_deg`` less this where the map allows, in [deg] (> 0); None: the plan
            ignores the tilt. A file without the key takes the default.
        tilt_weight: A move at the tilt limit costs 1 + this times its travel (see
            `LatticePlanner`'s ``tilt_weight``).
        tilt_on_feet: Weigh the tilt on the heights the robots' feet rest at as MuJoCo
            simulates the map (its heightfield's triangles under each robot's sphere,
            `testbed.terrain.contact`), which see the tilt a rock beside a robot gives
            the object; False (the default): on the map's bilinear heights.
    """

    margin_m: float = 0.5
    margin_weight: float = 10.0
    lookahead_m: float = 4.0
    lookahead_clearance_m: float = 0.0
    heed_below_plan_m: float | None = None
    heed_within_m: float | None = None
    lookahead_on_plan: bool = False
    rigid: bool = False
    share_avoidance: bool = False
    tangent_aim: bool = False
    barrier_rate: float = 0.0
    barrier_margin_m: float = 0.05
    spacing_m: float = 1.0
    headings: int = 32
    tilt_margin_deg: float | None = 0.5
    tilt_weight: float = 10.0
    tilt_on_feet: bool = False

    def __post_init__(self) -> None:
        flags = ("lookahead_on_plan", "rigid", "share_avoidance", "tangent_aim",
                 "tilt_on_feet")  # yes or no
        for flag in flags:
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"guidance {flag!r} must be true or false, got "
                                 f"{getattr(self, flag)!r}")
        optional = ("heed_below_plan_m", "heed_within_m", "tilt_margin_deg")
        for f in fields(self):
            if f.name in flags or (f.name in optional and getattr(self, f.name) is None):
                continue
            value = finite_number(getattr(self, f.name))
            zero = f.name in ("margin_m", "margin_weight", "lookahead_clearance_m",
                              "heed_below_plan_m", "heed_within_m", "tilt_weight",
                              "barrier_rate", "barrier_margin_m")
            if value is None or value < 0 or (not zero and value <= 0):
                raise ValueError(f"guidance {f.name!r} must be a finite number "
                                 f"{'>= 0' if zero else '> 0'}, got "
                                 f"{getattr(self, f.name)!r}")
        for flag in ("share_avoidance", "tangent_aim"):
            if getattr(self, flag) and not self.rigid:
                raise ValueError(f"guidance {flag!r} needs 'rigid': true")
        if self.barrier_rate > 0 and not self.share_avoidance:
            raise ValueError("guidance 'barrier_rate' needs 'share_avoidance': true")
        if not float(self.headings).is_integer() or self.headings < 4:
            raise ValueError(f"guidance 'headings' must be an integer >= 4, got "
                             f"{self.headings!r}")

    @classmethod
    def from_dict(cls, data: Any) -> Guidance:  # noqa: ANN401
        """From a controller file's ``guidance`` object (missing keys take the defaults).

        Raises:
            ValueError: For an unknown key or a bad value (naming it).
        """
        if not isinstance(data, dict):
            raise ValueError("'guidance' must be an object")
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown guidance setting {unknown[0]!r} (valid: "
                             f"{', '.join(f.name for f in fields(cls))})")
        values = dict(data)
        if "headings" in values and isinstance(values["headings"], float) \
                and values["headings"].is_integer():
            values["headings"] = int(values["headings"])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """As a controller file holds it."""
        return asdict(self)


_PLANS: dict[tuple[int, Guidance], tuple[weakref.ref, Plan | None]] = {}


def world_planner(world: World, clearance_m: float, spacing_m: float = 1.0, headings: int = 32,
                  soft_m: float = 0.0, soft_weight: float = 10.0,
                  tilt_margin_deg: float | None = 0.5, tilt_weight: float = 10.0,
                  truth: bool = False, on_feet: bool = False) -> LatticePlanner:
    """A planner for a world's team on the map the team knows, the prior
    (``world.prior_tmap``; the truth itself where a scenario has neither a ``[prior]`` nor
    rocks), or with ``truth`` on the ground truth (an oracle that knows every rock). It records
    the object's static tilt on that map's surface (NoData filled) and, with
    ``tilt_margin_deg`` (None: it ignores the tilt), keeps it below the scenario's
    ``max_tilt_deg`` less that margin where it can, with ``on_feet`` on the heights the
    robots' feet rest at (`testbed.terrain.contact.RestSurface`); the other arguments are
    `LatticePlanner`'s."""
    limit = None if tilt_margin_deg is None else world.scenario.limits.max_tilt_deg
    tmap, ground = _known(world, truth)
    if on_feet:
        ground = RestSurface.of(ground, world.scenario.robot.radius_m)
    return LatticePlanner(tmap, world.layout.offsets, clearance_m, spacing_m, headings,
                          soft_m=soft_m, soft_weight=soft_weight, elevation=ground,
                          tilt_limit_deg=limit,
                          tilt_margin_deg=0.5 if tilt_margin_deg is None else tilt_margin_deg,
                          tilt_weight=tilt_weight)


def _known(world: World, truth: bool = False) -> tuple[TraversabilityMap, ElevationMap]:
    """The traversability map and the surface a plan is made on: the prior's, or the truth's."""
    if truth:
        return world.tmap, world.ground
    return world.prior_tmap, world.prior_ground


def plan_settings(world: World, clearance_m: float, spacing_m: float, headings: int,
                  soft_m: float, soft_weight: float, tilt_margin_deg: float | None,
                  tilt_weight: float, on_feet: bool = False) -> tuple[float, ...]:
    """`world_planner`'s settings as `store.plan_key` takes them (NaN: the tilt ignored;
    with ``on_feet``, the feet's radius last, so that the other plans keep their keys)."""
    tilt = (math.nan, math.nan) if tilt_margin_deg is None else (
        world.scenario.limits.max_tilt_deg, tilt_margin_deg)
    feet = (world.scenario.robot.radius_m,) if on_feet else ()
    return (clearance_m, spacing_m, headings, soft_m, soft_weight, *tilt, tilt_weight, *feet)


def guide_plan(world: World, guidance: Guidance) -> Plan | None:
    """The plan a guided team follows on a world (see the module docstring), or None.

    Computed once per world and guidance in a process, and kept across processes in the
    plan store if one is set (`testbed.planning.store`).
    """
    key = (id(world), guidance)
    hit = _PLANS.get(key)
    if hit is not None and hit[0]() is world:
        return hit[1]
    clearance = world.scenario.limits.collision_threshold_m
    settings = (guidance.spacing_m, guidance.headings, guidance.margin_m,
                guidance.margin_weight, guidance.tilt_margin_deg, guidance.tilt_weight)
    where = store.folder()
    found, plan = False, None
    if where is not None:
        start, goal = world.layout.start, world.layout.goal
        tmap, ground = _known(world)
        stored = store.plan_key(tmap.traversable, (tmap.dx, tmap.dy), world.layout.offsets,
                                np.array([[start.x, start.y, start.yaw],
                                          [goal.x, goal.y, goal.yaw]]),
                                plan_settings(world, clearance, *settings,
                                              guidance.tilt_on_feet),
                                elevation=ground.elevation)
        found, plan = store.load(where, stored)
    if not found:
        planner = world_planner(world, clearance, *settings, on_feet=guidance.tilt_on_feet)
        plan = planner.plan(world.layout.start, world.layout.goal)
        if where is not None:
            store.save(where, stored, plan)
    for k in [k for k, (ref, _) in _PLANS.items() if ref() is None]:
        del _PLANS[k]  # forget worlds that are gone
    _PLANS[key] = (weakref.ref(world), plan)
    return plan


def guide_points(world: World, guidance: Guidance) -> np.ndarray:
    """(M, N, 2) the robot paths a guided team follows on a world: its plan's, or without a
    plan each robot's straight line from its start to its target."""
    plan = guide_plan(world, guidance)
    if plan is not None:
        return plan.robot_paths
    return np.stack([world.start_positions(), world.scenario.team.target])

