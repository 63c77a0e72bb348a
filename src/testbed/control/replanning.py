"""The re-planning guided GFS: a guided team that learns the ground as it drives and re-plans.

Each robot starts from the plan made on the prior map (`testbed.planning.guide`). As it drives
it senses the true ground within its sensing range and shares it over the modelled link
(`testbed.control.knowledge`), so every robot holds the same map and the same team positions
at every step. Every robot checks the plan against that map in the same way, so they re-plan
together and to the same plan: where the team's remaining plan, within ``horizon_m`` of the
team's place on it, comes within the collision threshold plus ``replan_slack_m`` of a newly
known obstacle, or passes a robot over a newly sensed height (a rock too small to be an
obstacle) where the object's static tilt on the shared surface is over the limit less the
plan's tilt margin, it re-plans the stretch from the team's pose (fitted to the shared positions)
to a pose of the old plan ``rejoin_m`` beyond the last blocked place, on a window of the map
around them (`testbed.planning.local`; a wider window, then the whole map, where that has no
plan), and splices it in. Where even the whole map has no such stretch (or at once after the
windows, with ``whole_map_to_goal``; or where the stretch is a detour, with
``detour_check_m``, and that is shorter), it plans from its pose to its goal on the whole map;
where that has no plan either, at the collision threshold and on a lattice twice as fine,
the shared map (the prior, with the truth wherever a robot sensed it) has no way to the goal,
and the team halts (`halted`: the episode ends "halted") rather than drive on into what
blocks it. The FIS1/FIS2 deadlock (FIS1 pulling to a look-ahead point behind an
obstacle, FIS2 pushing back, the rigid object standing still) is detected from the same
shared positions: a team whose place on its plan has moved less than ``stall_m`` in
``stall_s`` re-plans from where it stands with ``stall_extra_m`` more clearance, so the new
stretch leaves room around what held it. Each robot then steers along its own path of the
plan as the guided GFS does (`testbed.control.guided.GuidedGFS`, its heed rule reading the
path's clearance on the shared map).

Planning takes no simulated time (the simulation waits for it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from testbed.control.guided import SPACING_M, GuidedGFS, RobotPaths, steer
from testbed.control.knowledge import Link, TeamKnowledge, disc_cells
from testbed.control.sensing import Observation
from testbed.planning.guide import Guidance, guide_plan
from testbed.planning.local import (
    centre_along,
    dense_poses,
    fit_pose,
    plan_between,
    robot_paths,
    splice,
)
from testbed.planning.tilt import max_tilt
from testbed.terrain.clearance import ClearanceField
from testbed.terrain.contact import RestSurface
from testbed.terrain.elevation import ElevationMap

if TYPE_CHECKING:
    from testbed.control.gfs import GFSController
    from testbed.control.rigid import RigidGFS
    from testbed.sim.world import World


@dataclass(frozen=True)
class Replanning:
    """When and how a guided team re-plans.

    Attributes:
        horizon_m: How far ahead of the team's place the plan is checked, in [m] of the
            object centre's travel.
        replan_slack_m: A plan point nearer than the collision threshold plus this to a newly
            known obstacle (the nearest point of its cell) is blocked, in [m].
        rejoin_m: The re-planned stretch rejoins the old plan this far beyond its last blocked
            place, in [m].
        window_m: Room around the stretch's ends on the window it is planned on, in [m].
        stall_s: A team whose place on the plan moved less than ``stall_m`` in this long is
            stalled, in [s].
        stall_m: See ``stall_s``, in [m].
        stall_extra_m: A stalled team re-plans with this much more clearance, in [m].
        hazard_m: A sensed height this far above the prior's is a hazard the plan keeps the
            clearance from, as from an obstacle (a rock too small for the analysis, which
            tilts the object when a robot drives over it), in [m]; None: none.
        clearance_extra_m: A re-plan asks for this much more clearance than it needs, and
            takes the clearance it needs only where that has no plan, so that a robot that
            strays from its new path a little does not come within the threshold of what
            the plan went round, in [m].
        bump_widen_m: The re-planner weighs the tilt on the shared surface with each sensed
            height above the prior's widened by this much (the highest such height within
            this distance of a cell), so that a plan passes a small rock this much wider
            than its top and a robot that strays from its path does not climb it; the
            ``tilted`` check reads the same surface, in [m]; 0: the shared surface itself.
        whole_map_to_goal: Where neither window has a stretch back to the old plan, plan on
            the whole map from the team's pose to its goal rather than back to the old plan
            (which on the whole map may go far round to rejoin a plan made on the prior).
        detour_check_m: Where a re-plan back to the old plan leaves the team more than this
            much more plan than it had, it also plans to its goal on the whole map at the
            same clearance and takes that plan where it is shorter (a stretch that must go
            round to rejoin a plan made on the prior, where the goal lies the other way), in
            [m]; None: never.
        link: The broadcast the robots share their sensing and positions over.
    """

    horizon_m: float = 30.0
    replan_slack_m: float = 0.3
    rejoin_m: float = 8.0
    window_m: float = 12.0
    stall_s: float = 8.0
    stall_m: float = 0.5
    stall_extra_m: float = 0.3
    hazard_m: float | None = None
    clearance_extra_m: float = 0.0
    bump_widen_m: float = 0.0
    whole_map_to_goal: bool = False
    detour_check_m: float | None = None
    link: Link = field(default_factory=Link)


@dataclass
class _Team:
    """One episode's team: what it knows, its plan, and how it is getting on."""

    world: World
    knowledge: TeamKnowledge
    poses: np.ndarray  # (M, 3) the plan's dense poses
    along: np.ndarray  # (M,) the centre's distance along them [m]
    place: int = 0  # the team's place on the plan (an index of poses)
    replans: int = 0
    stalls: int = 0
    best: float = 0.0  # the farthest place reached since the stall window began [m]
    since: float = 0.0  # when that window began [s]
    log: list[tuple[float, str]] = field(default_factory=list)
    paths: RobotPaths | None = None  # the plan's robot paths, with their clearance then
    halted: bool = False  # the shared map has no way to the goal: the team stopped


class ReplanningGFS:
    """A guided GFS bound to its worlds that re-plans as its robots learn the ground.

    Args:
        gfs: The fuzzy controller.
        guidance: How the plans are made and steered along.
        worlds: One world per episode.
        replanning: When and how to re-plan.
    """

    name = "gfs-guided"

    def __init__(self, gfs: GFSController, guidance: Guidance, worlds: Sequence[World],
                 replanning: Replanning | None = None) -> None:
        self.gfs, self.guidance = gfs, guidance
        self.rules = replanning or Replanning()
        self.teams = [self._team(w) for w in worlds]
        self.inner = self._steer()

    def _team(self, world: World) -> _Team:
        offsets = world.layout.offsets
        plan = guide_plan(world, self.guidance)
        if plan is not None:
            poses = dense_poses(plan.poses, offsets)
        else:  # no plan on the prior: a straight move (the reactive GFS, until it re-plans)
            s, g = world.layout.start, world.layout.goal
            poses = dense_poses(np.array([[s.x, s.y, s.yaw], [g.x, g.y, g.yaw]]), offsets)
        link = Link(**{**self.rules.link.__dict__})
        knowledge = TeamKnowledge(world.prior_tmap, world.tmap, world.sensing_range_m, link,
                                  world.scenario.name, world.prior_ground, world.ground,
                                  self.rules.hazard_m)
        return _Team(world, knowledge, poses, centre_along(poses))

    def _paths(self, team: _Team) -> RobotPaths:
        """The team's robot paths, with their clearance on the shared map as it was when the
        plan was made (computed once a plan, so that a team's steering never depends on when
        another episode of the batch re-plans)."""
        if team.paths is None:
            paths = RobotPaths.of(robot_paths(team.poses, team.world.layout.offsets), SPACING_M)
            team.paths = paths.with_clearance(team.knowledge.shared_map())
        return team.paths

    def _steer(self) -> GuidedGFS | RigidGFS:
        return steer(self.gfs, [self._paths(t) for t in self.teams], self.guidance,
                     [t.world for t in self.teams], self.rules.link)

    def link_record(self, e: int) -> dict:
        """What episode e's link carried and how its team re-planned (for metrics.json)."""
        t = self.teams[e]
        shared = getattr(self.inner, "link_record", None)  # the shared pushes' broadcast
        extra = {} if shared is None else {"pushes": shared(e)}
        return {**extra, **t.knowledge.link.to_dict(), "messages": t.knowledge.messages,
                "resends": t.knowledge.resends, "replans": t.replans, "stalls": t.stalls,
                "events": [f"{s:.1f} s: {what}" for s, what in t.log]}

    def halted(self) -> list[int]:
        """The episodes whose teams halted, finding no way to their goals (`_replan`)."""
        return [e for e, t in enumerate(self.teams) if t.halted]

    def __call__(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) commands: each team learns, re-plans where it must, then steers (a halted
        team stands still)."""
        changed = []
        for row, e in enumerate(np.asarray(obs.episode, dtype=np.intp)):
            team = self.teams[e]
            dt = team.world.scenario.simulation.control_dt_s
            k = int(round(float(obs.time_s[row]) / dt))
            if self._update(team, k, float(obs.time_s[row]), obs.position[row]):
                changed.append(e)
        if changed:
            old = self.inner
            self.inner = self._steer()
            self.inner.follow_on(old, changed)  # a new plan starts where its team is
        commands = self.inner(obs)
        stopped = [row for row, e in enumerate(np.asarray(obs.episode, dtype=np.intp))
                   if self.teams[e].halted]
        commands[stopped] = 0.0
        return commands

    def _update(self, team: _Team, k: int, t: float, positions: np.ndarray) -> bool:
        """One step of a team's knowledge; True where its plan changed."""
        new = team.knowledge.step(k, positions)
        if team.knowledge.positions is None or team.halted:
            return False
        offsets = team.world.layout.offsets
        here = fit_pose(team.knowledge.positions, offsets)
        self._locate(team, here)
        thr = team.world.scenario.limits.collision_threshold_m
        if new.size:
            blocked = self._blocked(team, new, thr + self.rules.replan_slack_m)
            if blocked is not None and self._replan(team, here, blocked, thr, "blocked"):
                return True
        if team.knowledge.bumps.size and self.guidance.tilt_margin_deg is not None:
            tilted = self._tilted(team, team.knowledge.bumps)
            if tilted is not None and self._replan(team, here, tilted, thr, "tilted"):
                return True
        at_end = team.along[-1] - team.along[team.place] < self.guidance.lookahead_m
        if team.along[team.place] >= team.best + self.rules.stall_m or at_end:
            team.best, team.since = team.along[team.place], t
        elif t - team.since >= self.rules.stall_s:
            team.stalls += 1
            team.best, team.since = team.along[team.place], t
            if self._replan(team, here, team.place, thr + self.rules.stall_extra_m, "stalled"):
                return True
        return False

    def _locate(self, team: _Team, here: np.ndarray) -> None:
        """Move the team's place to the plan pose nearest its fitted pose, looking ahead only
        (at most ``horizon_m``), so that a plan passing near itself does not make it jump."""
        ahead = np.flatnonzero(team.along <= team.along[team.place] + self.rules.horizon_m)
        ahead = ahead[ahead >= team.place]
        gap = np.hypot(*(team.poses[ahead, :2] - here[:2]).T)
        team.place = int(ahead[gap.argmin()])

    def _blocked(self, team: _Team, cells: np.ndarray, reach: float) -> int | None:
        """The last index of the plan ahead (within the horizon) that a robot's path passes
        within ``reach`` of one of these obstacle cells (flat indices), or None."""
        tm = team.knowledge.truth
        nx = tm.traversable.shape[1]
        centres = np.column_stack([(cells % nx) * tm.dx, (cells // nx) * tm.dy])
        half = 0.5 * math.hypot(tm.dx, tm.dy)
        ahead = self._ahead(team)
        pts = robot_paths(team.poses[ahead], team.world.layout.offsets)  # (A, N, 2)
        d, _ = cKDTree(centres).query(pts.reshape(-1, 2))
        near = (d.reshape(pts.shape[:2]) - half <= reach).any(axis=1)
        return int(ahead[near].max()) if near.any() else None

    def _ahead(self, team: _Team) -> np.ndarray:
        """Indices of the plan's poses from the team's place to ``horizon_m`` on."""
        return np.flatnonzero((np.arange(len(team.along)) >= team.place)
                              & (team.along <= team.along[team.place] + self.rules.horizon_m))

    def _tilted(self, team: _Team, cells: np.ndarray) -> int | None:
        """The last index of the plan ahead where a robot passes within a cell of a newly
        sensed height and the object's static tilt on the shared surface is over the limit
        less the margin (a rock too small to be an obstacle, under a robot), or None."""
        tm = team.knowledge.truth
        nx = tm.traversable.shape[1]
        centres = np.column_stack([(cells % nx) * tm.dx, (cells // nx) * tm.dy])
        ahead = self._ahead(team)
        offsets = team.world.layout.offsets
        pts = robot_paths(team.poses[ahead], offsets)
        d, _ = cKDTree(centres).query(pts.reshape(-1, 2))
        reach = 1.5 * max(tm.dx, tm.dy) + self.rules.bump_widen_m
        near = (d.reshape(pts.shape[:2]) <= reach).any(axis=1)
        if not near.any():
            return None
        limit = team.world.scenario.limits.max_tilt_deg - self.guidance.tilt_margin_deg
        tilt = max_tilt(self._surface(team), team.poses[ahead[near]], offsets)
        over = ahead[near][tilt > limit]
        return int(over.max()) if over.size else None

    def _surface(self, team: _Team) -> ElevationMap | None:
        """The surface the team weighs the tilt on: the shared one, with each sensed height
        above the prior's widened by ``bump_widen_m`` (`Replanning`), its heights those the
        feet rest at where the guidance weighs the tilt on them (``tilt_on_feet``)."""
        ground = team.knowledge.shared_ground()
        w = self.rules.bump_widen_m
        if ground is not None and w > 0:
            prior = team.world.prior_ground.elevation
            bump = np.maximum(ground.elevation - prior, 0.0)
            r, c = disc_cells(w, ground.dx, ground.dy)
            foot = np.zeros((2 * r.max() + 1, 2 * c.max() + 1), dtype=bool)
            foot[r + r.max(), c + c.max()] = True
            wide = ndimage.maximum_filter(bump, footprint=foot, mode="constant", cval=0.0)
            ground = ElevationMap(np.maximum(ground.elevation, prior + wide), ground.dx,
                                  ground.dy, "shared, widened")
        if ground is not None and self.guidance.tilt_on_feet:
            ground = RestSurface.of(ground, team.world.scenario.robot.radius_m)
        return ground

    def _shorter(self, team: _Team, new: np.ndarray, goal_i: int, why: str,
                 way: Callable[[np.ndarray, float], np.ndarray | None], clearance: float
                 ) -> tuple[np.ndarray, int, str]:
        """A stretch ``new`` back to old pose ``goal_i``, or, where that leaves more than
        ``detour_check_m`` more plan than the team had and a plan to the goal on the whole map
        at the same clearance (``way(to, clearance)``, `_replan`'s planner) is shorter, that
        plan (ending at the old plan's last pose)."""
        limit = self.rules.detour_check_m
        left = centre_along(new)[-1] + team.along[-1] - team.along[goal_i]
        if limit is None or left <= team.along[-1] - team.along[team.place] + limit:
            return new, goal_i, why
        direct = way(team.poses[-1], clearance)
        if direct is None or centre_along(direct)[-1] >= left:
            return new, goal_i, why
        return direct, len(team.poses) - 1, why + ", to the goal, shorter"

    def _replan(self, team: _Team, here: np.ndarray, last: int, clearance: float,
                why: str) -> bool:
        """Re-plan from the fitted pose to the old plan beyond index ``last``; True if done."""
        r = self.rules
        goal_i = int(np.searchsorted(team.along, team.along[last] + r.rejoin_m))
        goal_i = min(goal_i, len(team.poses) - 1)
        start = here.copy()
        start[2] = team.poses[team.place, 2] + math.remainder(
            here[2] - team.poses[team.place, 2], 2 * math.pi)  # the plan's turn, unwrapped
        shared, ground = team.knowledge.shared_map(), self._surface(team)
        g = self.guidance
        tilt = None if g.tilt_margin_deg is None else team.world.scenario.limits.max_tilt_deg
        offsets = team.world.layout.offsets
        thr = team.world.scenario.limits.collision_threshold_m
        # the clearances asked for, most first: the extra, the one needed, the threshold
        asked = sorted({clearance + r.clearance_extra_m, clearance, thr}, reverse=True)
        field = ClearanceField([shared])

        def clear_of(poses: np.ndarray) -> np.ndarray:
            _, d = field.query(robot_paths(poses, offsets).reshape(1, -1, 2))
            return d.reshape(len(poses), -1).min(axis=1)

        def way(to: np.ndarray, c: float, window: float = 0.0, spacing: float = g.spacing_m,
                headings: int = g.headings) -> np.ndarray | None:
            """A plan from the team's pose to pose ``to`` keeping ``c`` (window 0: the whole
            map), or None."""
            return plan_between(shared, ground, offsets, start, to, c, window, g.margin_m,
                                g.margin_weight, tilt, spacing, headings)

        start_d = float(clear_of(start[None])[0])
        rest_d = clear_of(team.poses[goal_i:])
        new, kept = None, thr
        windows = (r.window_m, 3 * r.window_m) + (() if r.whole_map_to_goal else (0.0,))
        for c in asked:
            ok = np.flatnonzero(rest_d > c)
            if start_d <= c or not ok.size:  # no plan starts or ends there at c
                continue
            at = goal_i + int(ok[0])  # the first pose of the old plan clear at c from there
            for window in windows:
                new = way(team.poses[at], c, window)
                if new is not None:
                    goal_i, kept = at, c
                    break
            if new is not None:
                new, goal_i, why = self._shorter(team, new, goal_i, why, way, c)
                break
        if new is None:  # no way back to the old plan: a way to the goal, if there is one,
            # on the whole map, the last try at the threshold on a lattice twice as fine
            tries = [(c, g.spacing_m, g.headings) for c in asked]
            tries.append((thr, g.spacing_m / 2, 2 * g.headings))
            for c, spacing, headings in tries:
                if start_d > c:
                    new = way(team.poses[-1], c, 0.0, spacing, headings)
                if new is not None:
                    goal_i, kept = len(team.poses) - 1, c
                    why += ", to the goal"
                    break
        team.replans += 1
        t = team.knowledge.positions_step * team.world.scenario.simulation.control_dt_s
        if new is None:
            if start_d > thr:  # from where it is, clear, the shared map has no way at all
                team.halted = True
                team.log.append((t, f"{why}: no way to the goal on the shared map, halted"))
            else:
                team.log.append((t, f"{why}: no plan, the old one kept"))
            return False
        team.poses, team.paths = splice(team.poses, goal_i, new), None
        team.along = centre_along(team.poses)
        team.place, team.best, team.since = 0, 0.0, t
        team.log.append((t, f"{why}: re-planned {len(new)} poses keeping {kept:.2f} m"))
        return True

