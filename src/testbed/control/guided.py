"""The planner-guided GFS: each robot steers its FIS1 to a look-ahead point of its own path.

Every robot holds the team's plan (the same plan: each computes it from the same map and task;
`testbed.planning.lattice`), so it knows its own path: its vertex of the object along the
plan. While driving it knows only its own position and heading. It tracks how far along its
path it is (the nearest path point within a window ahead of where it was, so that a path
passing near itself does not make it jump), and its FIS1 target is the point ``lookahead_m``
further along (or less, near an obstacle, with ``lookahead_clearance_m``: the look-ahead
shrinks with the robot's own sensed obstacle distance); once that reaches the path's end,
its target is its real target (with ``lookahead_on_plan``, the look-ahead is measured along
the plan, the same for every robot, so that in a turn every robot aims at its vertex of the
same future pose of the object rather than each at a point of its own path). FIS2 still
avoids the nearest obstacle, except on the way in: a robot whose target is its real one heeds
an obstacle only if it is nearer than that target. (Without this rule, teams stopped 0.2-0.5 m
short of targets that lie near obstacles, held where four robots' FIS1 and FIS2 terms
cancelled: 6 of 100 benchmark maps.) With ``heed_below_plan_m`` set, FIS2 also ignores an
obstacle that its plan already passes: one no nearer than the robot's own path keeps at its
place, less that slack (each robot holds the map, so it knows its path's clearance), so that
in a tight passage FIS1 keeps the robot on its path and FIS2 acts only when it drifts towards
an obstacle. A robot that finds itself more than ``relocate_m`` from
its path finds its place on the whole path again, from where it is, without asking the others.

`GuidedController` is what a guided controller file loads to: the GFS and its `Guidance`;
an episode runner binds it to its worlds (`GuidedController.bind`), which plans each world once
(`testbed.planning.guide`) and gives the `GuidedGFS` that drives.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from testbed.control.gfs import GFSController
from testbed.control.sensing import Observation, relative_angle, wrap_angle
from testbed.planning.guide import Guidance, guide_plan, guide_points
from testbed.terrain.clearance import ClearanceField

if TYPE_CHECKING:
    from testbed.control.knowledge import Link
    from testbed.control.replanning import Replanning, ReplanningGFS
    from testbed.control.rigid import RigidGFS
    from testbed.sim.world import World
    from testbed.terrain.traversability import TraversabilityMap

_WINDOW_M = 6.0  # how far ahead along its path a robot looks for its place [m]
SPACING_M = 0.25  # a guided robot's path is thinned to samples this far apart [m]
DENSE_M = 0.02  # `RobotPaths.off_path` measures to points this far apart along a path [m]


@dataclass(frozen=True)
class RobotPaths:
    """One plan's robot paths, with each sample's distance along its robot's path.

    Attributes:
        points: (M, N, 2) robot positions along the plan in [m].
        along: (M, N) distance along each robot's path in [m].
        clearance: (M, N) each sample's distance from the nearest obstacle or map edge in
            [m] (`with_clearance`), or None where not measured.
    """

    points: np.ndarray = field(repr=False)
    along: np.ndarray = field(repr=False)
    clearance: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def of(cls, points: np.ndarray, spacing_m: float = 0.0) -> RobotPaths:
        """From (M, N, 2) sampled robot paths (a plan's ``robot_paths``); with
        ``spacing_m``, thinned to the first sample of every ``spacing_m`` of the farthest
        travelling robot's path, and the last."""
        if spacing_m > 0 and len(points) > 2:
            step = np.hypot(*np.diff(points, axis=0).transpose(2, 0, 1)).max(axis=1)
            bins = np.floor(np.concatenate([[0.0], np.cumsum(step)]) / spacing_m)
            keep = np.flatnonzero(np.diff(bins, prepend=-1.0) > 0)
            points = points[np.union1d(keep, [len(points) - 1])]
        steps = np.diff(points, axis=0)
        seg = np.hypot(steps[..., 0], steps[..., 1])
        return cls(points, np.concatenate([np.zeros((1, points.shape[1])),
                                           np.cumsum(seg, axis=0)]))

    def with_clearance(self, tmap: TraversabilityMap) -> RobotPaths:
        """These paths with each sample's clearance on a map (the exact distance the robots
        sense, `testbed.terrain.clearance.ClearanceField`)."""
        _, d = ClearanceField([tmap]).query(self.points.reshape(1, -1, 2))
        return RobotPaths(self.points, self.along, d.reshape(self.along.shape))

    def plan_along(self) -> np.ndarray:
        """(M, N) the distance along the plan at each sample, the same for every robot: the
        farthest-travelling robot's, step by step (so that where the team turns, every
        robot's look-ahead reaches the same pose of the plan)."""
        step = np.diff(self.along, axis=0).max(axis=1, initial=0.0)
        shared = np.concatenate([[0.0], np.cumsum(step)])
        return np.repeat(shared[:, None], self.along.shape[1], axis=1)

    @cached_property
    def _trees(self) -> list[cKDTree]:
        """Per robot, a KD-tree of its path's points every at most ``DENSE_M``."""
        trees = []
        for i in range(self.points.shape[1]):
            line, along = self.points[:, i], self.along[:, i]
            at = np.linspace(0.0, along[-1], max(2, int(np.ceil(along[-1] / DENSE_M)) + 1))
            trees.append(cKDTree(np.column_stack([np.interp(at, along, line[:, 0]),
                                                  np.interp(at, along, line[:, 1])])))
        return trees

    def off_path(self, positions: np.ndarray) -> np.ndarray:
        """(T, N) each robot's distance from its own path (the nearest point of the whole
        polyline, to within ``DENSE_M / 2``), from (T, N, >=2) positions in [m]."""
        return np.column_stack([tree.query(positions[:, i, :2])[0]
                                for i, tree in enumerate(self._trees)])


def heeds(obs: Observation, at_end: np.ndarray, to_target: np.ndarray, clear: np.ndarray,
          place: np.ndarray, heed_within_m: float | None = None,
          heed_below_plan_m: float | None = None) -> np.ndarray:
    """(B, N) whether each robot's FIS2 heeds its obstacle: on the way in (``at_end``), only
    one nearer than its target (``to_target`` away); with ``heed_within_m``, only one nearer
    than that; before the way in, with ``heed_below_plan_m``, only one nearer than its path
    keeps at its place (``clear``, (E, M, N), at the sample ``place``, (B, N)) by more than
    that. The guided GFS's and the rigid steering's rule alike."""
    d = obs.obstacle_distance
    heed = ~at_end | (d <= to_target)
    if heed_within_m is not None:
        heed &= d < heed_within_m
    if heed_below_plan_m is None:
        return heed
    e = np.asarray(obs.episode, dtype=np.intp)
    keeps = clear[e[:, None], place, np.arange(place.shape[1])[None, :]]
    return heed & (at_end | (d < keeps - heed_below_plan_m))


def heeding(paths: RobotPaths, world: World, planned: bool) -> RobotPaths:
    """The paths with the clearance that ``heed_below_plan_m`` reads: its samples' on the map
    the team knows (the prior, `testbed.sim.world.World.prior_tmap`: the same map the plan
    was made on), or +inf where there is no plan (each robot's straight line, which may cross
    obstacles: FIS2 then heeds every obstacle)."""
    if planned:
        return paths.with_clearance(world.prior_tmap)
    return replace(paths, clearance=np.full(paths.along.shape, np.inf))


@dataclass(frozen=True, eq=False)
class GuidedGFS:
    """A GFS whose robots steer to look-ahead points of their own paths of a plan.

    Every (episode, robot) keeps its own place on its own path; a step's look-ups for all of
    them are one gather over a window of ``_span`` samples (enough to hold any stretch of
    ``max(_WINDOW_M, lookahead_m)`` of any path), so that a batch of many episodes costs no
    Python loop per robot.

    Attributes:
        gfs: The fuzzy controller (FIS1 and FIS2, one genome or one per episode).
        paths: One plan's robot paths per episode (row ``obs.episode``).
        lookahead_m: How far ahead along its path a robot's FIS1 target is, in [m]. The
            default, 4 m, was chosen on the training maps with an earlier genome: at 8 m
            the robots cut corners, and on train-2 one came within the threshold.
        lookahead_clearance_m: Nearer than this to its sensed obstacle, a robot's look-ahead
            is ``lookahead_m * d_o / lookahead_clearance_m``, in [m]; 0: always
            ``lookahead_m``.
        relocate_m: Farther than this from its path, a robot finds its place anew, in [m].
        heed_below_plan_m: FIS2 heeds only an obstacle nearer than the robot's own path
            keeps at its place by more than this, in [m] (the paths need their
            ``clearance``); None: every obstacle.
        lookahead_on_plan: Measure the look-ahead (and the window of a robot's place)
            along the plan (`RobotPaths.plan_along`), not along each robot's own path.
        heed_within_m: FIS2 heeds only an obstacle nearer than this, in [m]; None: no such
            bound.
    """

    gfs: GFSController
    paths: Sequence[RobotPaths]
    lookahead_m: float = 4.0
    lookahead_clearance_m: float = 0.0
    relocate_m: float = 3.0
    heed_below_plan_m: float | None = None
    lookahead_on_plan: bool = False
    heed_within_m: float | None = None
    name: str = "gfs-guided"
    _place: np.ndarray = field(init=False, repr=False)  # (E, N) each robot's sample index
    _clear: np.ndarray = field(init=False, repr=False)  # (E, M, N) the samples' clearance
    _points: np.ndarray = field(init=False, repr=False)  # (E, M, N, 2), the last repeated
    _along: np.ndarray = field(init=False, repr=False)  # (E, M, N), +inf beyond a path's end
    _last: np.ndarray = field(init=False, repr=False)  # (E,) each path's last sample
    _span: int = field(init=False, repr=False)

    @classmethod
    def steered(cls, gfs: GFSController, paths: Sequence[RobotPaths],
                guidance: Guidance) -> GuidedGFS:
        """The GFS on these paths, steering as a `Guidance` says (its look-ahead and rules)."""
        return cls(gfs, paths, lookahead_m=guidance.lookahead_m,
                   lookahead_clearance_m=guidance.lookahead_clearance_m,
                   heed_below_plan_m=guidance.heed_below_plan_m,
                   lookahead_on_plan=guidance.lookahead_on_plan,
                   heed_within_m=guidance.heed_within_m)

    def __post_init__(self) -> None:
        n = max((p.points.shape[1] for p in self.paths), default=0)
        m = max((len(p.along) for p in self.paths), default=1)
        points = np.zeros((len(self.paths), m, n, 2))
        along = np.full((len(self.paths), m, n), np.inf)
        clear = np.full((len(self.paths), m, n), np.inf)
        if self.heed_below_plan_m is not None and any(p.clearance is None for p in self.paths):
            raise ValueError("heed_below_plan_m needs the paths' clearance "
                             "(RobotPaths.with_clearance)")
        reach = max(_WINDOW_M, self.lookahead_m)
        span = 1
        for e, p in enumerate(self.paths):
            k = len(p.along)
            points[e, :k], points[e, k:] = p.points, p.points[-1]
            a = p.plan_along() if self.lookahead_on_plan else p.along
            along[e, :k] = a
            if p.clearance is not None:
                clear[e, :k], clear[e, k:] = p.clearance, p.clearance[-1]
            for i in range(a.shape[1]):
                ends = np.searchsorted(a[:, i], a[:, i] + reach, side="right")
                span = max(span, int((ends - np.arange(k)).max()) + 1)
        put = object.__setattr__
        put(self, "_place", np.zeros((len(self.paths), n), dtype=np.intp))
        put(self, "_points", points)
        put(self, "_along", along)
        put(self, "_clear", clear)
        put(self, "_last", np.array([len(p.along) - 1 for p in self.paths], dtype=np.intp))
        put(self, "_span", span)

    def follow_on(self, old: GuidedGFS, changed: Sequence[int]) -> None:
        """Take an earlier steering's places (a re-planning team's new plans): the episodes
        in ``changed`` start their new plans from the start."""
        self._place[:] = old._place
        self._place[list(changed)] = 0

    def _window(self, e: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ``_span`` samples from each robot's place on: along (R, N, K) and points
        (R, N, K, 2) (one flat gather: much faster than indexing three axes)."""
        _, m, n = self._along.shape
        idx = np.minimum(at[..., None] + np.arange(self._span), m - 1)  # (R, N, K)
        lin = (e[:, None, None] * m + idx) * n + np.arange(n)[None, :, None]
        return (np.take(self._along.reshape(-1), lin),
                np.take(self._points.reshape(-1, 2), lin, axis=0))

    def targets(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) every robot's FIS1 target, from its own position and path (`_look`)."""
        return self._look(obs)[0]

    def _look(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """(B, N, 2) every robot's FIS1 target, from its own position and path, and (B, N)
        whether that is its path's end.

        A robot's place is the nearest sample of its path no farther along than
        ``_WINDOW_M`` from where it was (the first such, in a tie), or on the whole path when
        that is farther than ``relocate_m`` (progress only grows, unless the robot is lost);
        its target is the first sample at least its look-ahead along from its place, or
        its path's last sample.
        """
        e = np.asarray(obs.episode, dtype=np.intp)
        pos = obs.position
        at = self._place[e]  # (R, N)
        along, pts = self._window(e, at)
        start = along[..., :1]  # along[at]
        gap = np.hypot(pts[..., 0] - pos[..., None, 0], pts[..., 1] - pos[..., None, 1])
        gap = np.where(along <= start + _WINDOW_M, gap, np.inf)
        j = gap.argmin(axis=-1)
        near = gap.min(axis=-1)
        place = at + j
        r, i = np.nonzero(near > self.relocate_m)
        if r.size:  # lost robots find their place on the whole path (not beyond its end)
            whole = self._points[e[r], :, i]  # (L, M, 2)
            d = np.hypot(whole[..., 0] - pos[r, i, None, 0], whole[..., 1] - pos[r, i, None, 1])
            d[np.arange(d.shape[1])[None, :] > self._last[e[r], None]] = np.inf
            place[r, i] = d.argmin(axis=1)
        self._place[e] = place
        along, _ = self._window(e, place)
        goal = along[..., :1] + self._reach(obs.obstacle_distance)
        last = self._last[e, None]
        k = np.minimum(place + (along < goal).sum(axis=-1), last)
        return self._points[e[:, None], k, np.arange(pos.shape[1])[None, :]], k == last

    def _reach(self, obstacle_distance: np.ndarray) -> float | np.ndarray:
        """The look-ahead: ``lookahead_m``, or (B, N, 1) shrunk near the sensed obstacles."""
        if self.lookahead_clearance_m <= 0:
            return self.lookahead_m
        scale = np.minimum(obstacle_distance / self.lookahead_clearance_m, 1.0)
        return (self.lookahead_m * scale)[..., None]

    def __call__(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) commands: the GFS on each robot's observation with its guided target."""
        tgt, at_end = self._look(obs)
        vec = tgt - obs.position
        dist = np.hypot(vec[..., 0], vec[..., 1])
        angle = relative_angle(obs.heading, vec)
        if obs.target_error is not None:  # a fault's sensing error (testbed.episodes.faults)
            dist = np.maximum(dist + obs.target_error[..., 0], 0.0)
            angle = wrap_angle(angle + obs.target_error[..., 1])
        guided = Observation(**{**obs.__dict__, "target": tgt, "target_distance": dist,
                                "target_angle": angle})
        e = np.asarray(obs.episode, dtype=np.intp)  # `_look` has just set the places
        return self.gfs(guided, heed=heeds(obs, at_end, dist, self._clear, self._place[e],
                                           self.heed_within_m, self.heed_below_plan_m))


def steer(gfs: GFSController, paths: Sequence[RobotPaths], guidance: Guidance,
          worlds: Sequence[World], link: Link | None = None) -> GuidedGFS | RigidGFS:
    """The steering a `Guidance` asks for on these paths (one per world): each robot to its
    own look-ahead point (`GuidedGFS`), or with ``rigid`` every robot along its vertex of
    the object's motion (`testbed.control.rigid.RigidGFS`; ``link`` carries the shared
    pushes of ``share_avoidance``)."""
    if guidance.rigid:
        from testbed.control.rigid import RigidGFS

        return RigidGFS.steered(gfs, paths, worlds, guidance, link)
    return GuidedGFS.steered(gfs, paths, guidance)


@dataclass(frozen=True, eq=False)
class GuidedController:
    """A guided GFS before it knows its maps: the GFS and how it plans and steers.

    Attributes:
        gfs: The fuzzy controller (one genome, or one per episode of the batch it is bound to).
        guidance: The plan's margin, the look-ahead and the planner's lattice.
        replanning: When and how the team re-plans (`testbed.control.replanning`); None:
            it follows its first plan.
    """

    gfs: GFSController
    guidance: Guidance = field(default_factory=Guidance)
    name: str = "gfs-guided"
    replanning: Replanning | None = None

    def bind(self, worlds: Sequence[World]) -> GuidedGFS | RigidGFS | ReplanningGFS:
        """The controller for a batch of episodes, one per world, each on its world's plan
        (with ``replanning``, one that re-plans as its robots learn the ground)."""
        g = self.guidance
        if self.replanning is not None:
            from testbed.control.replanning import ReplanningGFS

            return ReplanningGFS(self.gfs, g, worlds, self.replanning)
        paths = [RobotPaths.of(guide_points(w, g), SPACING_M) for w in worlds]
        if g.heed_below_plan_m is not None:
            paths = [heeding(p, w, guide_plan(w, g) is not None)
                     for p, w in zip(paths, worlds, strict=True)]
        return steer(self.gfs, paths, g, worlds)

    def __call__(self, obs: Observation) -> np.ndarray:
        """Not callable before `bind` (the episode runner binds it)."""
        raise TypeError("a guided controller drives only once bound to its worlds "
                        "(run it through testbed.episodes.runner)")
