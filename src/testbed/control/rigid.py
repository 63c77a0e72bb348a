"""Rigid steering: every robot drives its own vertex of one rigid motion of the object on its plan.

The guided GFS (`testbed.control.guided.GuidedGFS`) steers each robot's FIS1 to a look-ahead
point of its own path; four robots each pulling their own way through a rigid object push
against each other (the internal force, `testbed.sim.internal`) and spend energy doing it.
Here each robot instead works out the object's motion, from its own state only:

* the object's pose, from its own position, its own yaw (a welded robot turns with the object:
  its attitude sensor gives the object's yaw) and where it sits on the object (its offset, a
  constant of the team's layout): ``c = p_i - R(yaw) o_i``;
* the object's place on the plan (the plan pose nearest that pose, looking ahead a window
  from where it was, as `GuidedGFS` does for a robot on its path) and its look-ahead pose,
  ``lookahead_m`` further along the plan;
* FIS1 on the object: the distance from the object's pose to that look-ahead pose and the
  angle from the object's direction of travel (from its own successive estimates of the
  pose) give the object's speed and correction angle, hence its velocity ``v``; on the way
  in (the look-ahead pose is the goal's) the object heads straight for the goal at FIS1's
  speed, at least ``ARRIVE_MPS`` (a genome's FIS1 may give no speed near its target) and at
  most ``ARRIVE_GAIN`` times its distance, so that it arrives and stops there;
* the yaw rate ``w`` that turns the object to the look-ahead pose's yaw as it arrives there
  (at least ``MIN_TURN_MPS`` of travel's worth, at most ``MAX_YAW_RATE``);
* its own command: its vertex's velocity in that rigid motion, ``v + w x R(yaw) o_i``, plus
  its own FIS2 term for its nearest obstacle (with the guided GFS's heed rules).

Every robot computes the same pose from its own state (the object is rigid), so all compute
the same ``v`` and ``w``: the commands are one rigid motion, and only the FIS2 terms (each
robot's own obstacle) differ. No message passes. After the plan's end, the look-ahead pose is
the goal's (the pose that best fits the robots' targets).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from testbed.control.barrier import filter_motion
from testbed.control.gfs import GFSController, _sign
from testbed.control.guided import _WINDOW_M, RobotPaths, heeds
from testbed.control.knowledge import Link
from testbed.control.sensing import HEADING_MIN_SPEED, Observation, relative_angle, wrap_angle
from testbed.control.sharing import BOUNDS, PUSHES, PushBroadcast
from testbed.planning.guide import Guidance
from testbed.sim.internal import rigid_part

if TYPE_CHECKING:
    from testbed.sim.world import World

MIN_TURN_MPS = 0.2  # the yaw rate turns at least as if the object moved this fast [m/s]
MIN_TURN_M = 1.0  # ... and as if its look-ahead pose were at least this far [m]
MAX_YAW_RATE = 0.5  # the object's commanded yaw rate is capped at this [rad/s]
ARRIVE_GAIN = 1.0  # on the way in the object heads for the goal at most this x distance [1/s]
ARRIVE_MPS = 0.2  # ... and at least this fast where that allows (FIS1 may stop short) [m/s]


def plan_poses(points: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(M, 3) the object's poses (x, y, yaw) whose robots are (M, N, 2) points, each the
    least-squares rigid fit of the (N, 2) offsets (the 2-D Kabsch solution)."""
    o = np.asarray(offsets, dtype=float)
    om = o.mean(axis=0)
    pm = points.mean(axis=1)
    oc, pc = o - om, points - pm[:, None]
    yaw = np.arctan2((oc[:, 0] * pc[..., 1] - oc[:, 1] * pc[..., 0]).sum(axis=1),
                     (oc[None] * pc).sum(axis=(1, 2)))
    c, s = np.cos(yaw), np.sin(yaw)
    centre = pm - np.column_stack([c * om[0] - s * om[1], s * om[0] + c * om[1]])
    return np.column_stack([centre, yaw])


def _rotate(yaw: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(..., 2) body-frame vectors xy (..., 2) turned by yaw (...)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


@dataclass(frozen=True, eq=False)
class RigidGFS:
    """A guided GFS whose robots drive their vertices of one rigid motion of the object.

    Attributes:
        gfs: The fuzzy controller (FIS1 on the object's look-ahead, FIS2 on each robot's
            obstacle).
        paths: One plan's robot paths per episode (row ``obs.episode``).
        offsets: Per episode, (N, 2) the robots' places on the object, in its frame [m].
        lookahead_m: How far ahead along the plan the object's look-ahead pose is, in [m]
            (of the farthest-travelling robot's path, `RobotPaths.plan_along`).
        lookahead_clearance_m: As `GuidedGFS`'s: nearer than this to its sensed obstacle, a
            robot's look-ahead is ``lookahead_m * d_o / lookahead_clearance_m`` (its own
            sensing: the robots then aim at nearer poses, not quite one motion), in [m];
            0: always ``lookahead_m``.
        relocate_m: Farther than this from the plan, the object's place is sought on the
            whole plan, in [m].
        heed_below_plan_m: As `GuidedGFS`'s: FIS2 heeds only an obstacle nearer than the
            robot's own path keeps at the object's place by more than this, in [m].
        heed_within_m: FIS2 heeds only an obstacle nearer than this, in [m]; None: no such
            bound.
        tangent_aim: The object aims ``lookahead_m`` along the plan's tangent at its foot on
            the plan (`_tangent_aim`), not at the plan's look-ahead pose, whose chord cuts
            every curve; the look-ahead pose still sets the yaw.
        broadcast: With one, the robots share their FIS2 pushes and each adds the rigid
            part of the team's (`testbed.control.sharing`), not its own push.
        barrier_rate: With a rate > 0 [1/s] (and a broadcast carrying the obstacle bounds),
            the robots also share their obstacles' bearings and room, and each drives its
            vertex of the rigid motion nearest its own that closes on no robot's obstacle
            faster than this rate times its room (`testbed.control.barrier`); 0: no filter.
        barrier_margin_m: A robot's room is its obstacle distance less the collision
            threshold and this, in [m].
        thresholds: Each episode's collision threshold, in [m] (the barrier's).
        control_dt_s: The control period, in [s] (the broadcast counts steps by it).
    """

    gfs: GFSController
    paths: Sequence[RobotPaths]
    offsets: Sequence[np.ndarray]
    lookahead_m: float = 4.0
    lookahead_clearance_m: float = 0.0
    relocate_m: float = 3.0
    heed_below_plan_m: float | None = None
    heed_within_m: float | None = None
    tangent_aim: bool = False
    broadcast: PushBroadcast | None = None
    barrier_rate: float = 0.0
    barrier_margin_m: float = 0.05
    thresholds: Sequence[float] = ()
    control_dt_s: float = 0.1
    name: str = "gfs-guided"
    _place: np.ndarray = field(init=False, repr=False)  # (E, N) each robot's sample index
    _memory: dict = field(init=False, repr=False)  # each robot's last pose, time, heading

    @classmethod
    def steered(cls, gfs: GFSController, paths: Sequence[RobotPaths], worlds: Sequence[World],
                guidance: Guidance, link: Link | None = None) -> RigidGFS:
        """The GFS on these paths (one per world), steering as a `Guidance` says; with
        ``share_avoidance``, the pushes go over ``link`` (default: `Link`'s defaults)."""
        offsets = [w.layout.offsets for w in worlds]
        broadcast = None
        if guidance.share_avoidance:
            broadcast = PushBroadcast([link or Link()] * len(worlds),
                                      [w.scenario.name for w in worlds],
                                      max((len(o) for o in offsets), default=0),
                                      BOUNDS if guidance.barrier_rate > 0 else PUSHES)
        dt = worlds[0].scenario.simulation.control_dt_s if worlds else 0.1
        return cls(gfs, paths, offsets, lookahead_m=guidance.lookahead_m,
                   lookahead_clearance_m=guidance.lookahead_clearance_m,
                   heed_below_plan_m=guidance.heed_below_plan_m,
                   heed_within_m=guidance.heed_within_m, tangent_aim=guidance.tangent_aim,
                   broadcast=broadcast, barrier_rate=guidance.barrier_rate,
                   barrier_margin_m=guidance.barrier_margin_m,
                   thresholds=[w.scenario.limits.collision_threshold_m for w in worlds],
                   control_dt_s=dt)

    @property
    def link_record(self):  # noqa: ANN201 (a callable, or None: the runner asks for it)
        """What each episode's broadcast carried (``link_record(e)``), or None without one."""
        return None if self.broadcast is None else self.broadcast.record

    def __post_init__(self) -> None:
        if len(self.offsets) != len(self.paths):
            raise ValueError(f"{len(self.paths)} paths but {len(self.offsets)} layouts")
        if self.heed_below_plan_m is not None and any(p.clearance is None for p in self.paths):
            raise ValueError("heed_below_plan_m needs the paths' clearance "
                             "(RobotPaths.with_clearance)")
        if self.barrier_rate > 0 and (self.broadcast is None or self.broadcast.carries
                                      != BOUNDS or len(self.thresholds) != len(self.paths)):
            raise ValueError("a barrier needs a broadcast of the obstacle bounds and each "
                             "episode's collision threshold")
        e_n = len(self.paths)
        n = max((p.points.shape[1] for p in self.paths), default=0)
        m = max((len(p.along) for p in self.paths), default=1)
        poses = np.zeros((e_n, m, 3))
        along = np.full((e_n, m), np.inf)
        targets = np.zeros((e_n, n, 2))
        clear = np.full((e_n, m, n), np.inf)
        reach = max(_WINDOW_M, self.lookahead_m)
        span = 1
        for e, (p, o) in enumerate(zip(self.paths, self.offsets, strict=True)):
            k = len(p.along)
            poses[e, :k], poses[e, k:] = plan_poses(p.points, o), plan_poses(p.points[-1:], o)
            a = p.plan_along()[:, 0]
            along[e, :k] = a
            targets[e] = p.points[-1]
            if p.clearance is not None:
                clear[e, :k], clear[e, k:] = p.clearance, p.clearance[-1]
            ends = np.searchsorted(a, a + reach, side="right")
            span = max(span, int((ends - np.arange(k)).max()) + 1)
        # a pose's distance counts a turn as the arc of the farthest robot from the centre
        arm = max((float(np.hypot(*(np.asarray(o) - np.asarray(o).mean(axis=0)).T).max())
                   for o in self.offsets), default=0.0)
        put = object.__setattr__
        put(self, "_place", np.zeros((e_n, n), dtype=np.intp))
        put(self, "_poses", poses)
        put(self, "_along", along)
        put(self, "_targets", targets)  # (E, N, 2) each robot's path's end
        put(self, "_clear", clear)
        put(self, "_offsets", np.stack([np.asarray(o, dtype=float) for o in self.offsets])
            if e_n else np.zeros((0, n, 2)))
        put(self, "_last", np.array([len(p.along) - 1 for p in self.paths], dtype=np.intp))
        put(self, "_span", span)
        put(self, "_arm", arm)
        put(self, "_memory", {"pose": np.full((e_n, n, 2), np.nan),
                              "time": np.full((e_n, n), np.nan),
                              "heading": np.full((e_n, n), np.nan)})

    def follow_on(self, old: RigidGFS, changed: Sequence[int]) -> None:
        """Take an earlier steering's places and memory (a re-planning team's new plans):
        the episodes in ``changed`` start their new plans from the start."""
        self._place[:] = old._place
        self._place[list(changed)] = 0
        for key, value in old._memory.items():
            self._memory[key][:] = value
        if self.broadcast is not None and old.broadcast is not None:
            object.__setattr__(self, "broadcast", old.broadcast)  # the messages in flight

    def object_pose(self, obs: Observation) -> np.ndarray:
        """(B, N, 3) the object's pose as each robot works it out from its own position and
        yaw and its offset."""
        if obs.yaw is None:
            raise ValueError("rigid steering needs each robot's yaw (Observation.yaw)")
        e = np.asarray(obs.episode, dtype=np.intp)
        centre = obs.position - _rotate(obs.yaw, self._offsets[e])
        return np.concatenate([centre, obs.yaw[..., None]], axis=-1)

    def _locate(self, e: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """(R, N) each robot's place for the object: the plan pose nearest the object's pose
        within ``_WINDOW_M`` along from its last place, or on the whole plan when that is
        farther than ``relocate_m``."""
        m = self._along.shape[1]
        at = self._place[e]
        idx = self._window(e, at)
        ee = e[:, None, None]
        win = self._poses[ee, idx]  # (R, N, K, 3)
        gap = self._gap(win, pose[..., None, :])
        gap = np.where(self._along[ee, idx] <= self._along[ee, at[..., None]] + _WINDOW_M,
                       gap, np.inf)
        place = np.take_along_axis(idx, gap.argmin(axis=-1)[..., None], axis=-1)[..., 0]
        r, i = np.nonzero(gap.min(axis=-1) > self.relocate_m)
        if r.size:
            whole = self._gap(self._poses[e[r]], pose[r, i, None, :])  # (L, M)
            whole[np.arange(m)[None, :] > self._last[e[r], None]] = np.inf
            place[r, i] = whole.argmin(axis=1)
        self._place[e] = place
        return place

    def _window(self, e: np.ndarray, at: np.ndarray) -> np.ndarray:
        """(R, N, K) the ``_span`` sample indices from each place ``at`` on, the last
        repeated beyond a plan's end."""
        return np.minimum(at[..., None] + np.arange(self._span), self._last[e][:, None, None])

    def _gap(self, poses: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """How far poses are from a pose: the centre's distance plus the turn's arc."""
        return (np.hypot(poses[..., 0] - pose[..., 0], poses[..., 1] - pose[..., 1])
                + self._arm * np.abs(wrap_angle(poses[..., 2] - pose[..., 2])))

    def __call__(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) commands: each robot's vertex of the object's motion plus its FIS2 term."""
        e = np.asarray(obs.episode, dtype=np.intp)
        b, n = obs.position.shape[:2]
        pose = self.object_pose(obs)
        place = self._locate(e, pose)
        ee = e[:, None]
        reach = self.lookahead_m
        if self.lookahead_clearance_m > 0:
            reach = self.lookahead_m * np.minimum(
                obs.obstacle_distance / self.lookahead_clearance_m, 1.0)
        goal = self._along[ee, place] + reach
        ahead = (self._along[ee[..., None], self._window(e, place)] < goal[..., None]).sum(-1)
        k = np.minimum(place + ahead, self._last[e][:, None])
        at_end = k == self._last[e][:, None]
        look = self._poses[ee, k]  # (R, N, 3)
        vec = look[..., :2] - pose[..., :2]
        if self.tangent_aim:
            vec = np.where(at_end[..., None], vec, self._tangent_aim(e, place, pose, reach, vec))
        dist = np.hypot(vec[..., 0], vec[..., 1])
        heading = self._heading(e, pose, obs.time_s, vec)
        angle = relative_angle(heading, vec)
        if obs.target_error is not None:  # a fault's sensing error (testbed.episodes.faults)
            dist = np.maximum(dist + obs.target_error[..., 0], 0.0)
            angle = wrap_angle(angle + obs.target_error[..., 1])
        y1, y2 = self.gfs.fis_outputs(Observation(**{
            **obs.__dict__, "target": look[..., :2], "target_distance": dist,
            "target_angle": angle}))
        v_t, beta_t = np.maximum(y1[:, 0], 0.0).reshape(b, n), y1[:, 1].reshape(b, n)
        v_o, beta_o = np.maximum(y2[:, 0], 0.0).reshape(b, n), y2[:, 1].reshape(b, n)
        dir_t = heading + _sign(angle) * beta_t
        # on the way in: straight at the goal, slowing in proportion as it nears (a heading
        # that turns by FIS1's correction would circle a point it cannot stop on)
        dir_t = np.where(at_end, np.arctan2(vec[..., 1], vec[..., 0]), dir_t)
        v_t = np.where(at_end, np.minimum(np.maximum(v_t, ARRIVE_MPS), ARRIVE_GAIN * dist), v_t)
        travel = np.maximum(v_t, MIN_TURN_MPS) / np.maximum(dist, MIN_TURN_M)
        rate = np.clip(wrap_angle(look[..., 2] - pose[..., 2]) * travel,
                       -MAX_YAW_RATE, MAX_YAW_RATE)
        arm = _rotate(obs.yaw, self._offsets[e])
        to_target = np.hypot(*(self._targets[e] - obs.position).transpose(2, 0, 1))
        v_o = np.where(heeds(obs, at_end, to_target, self._clear, place, self.heed_within_m,
                             self.heed_below_plan_m), v_o, 0.0)  # `GuidedGFS`'s rules
        dir_o = obs.heading - _sign(obs.obstacle_angle) * beta_o
        push = np.stack([v_o * np.cos(dir_o), v_o * np.sin(dir_o)], axis=-1)
        if self.barrier_rate > 0:
            v = np.stack([v_t * np.cos(dir_t), v_t * np.sin(dir_t)], axis=-1)
            return self._barred(e, obs, push, v, rate)
        if self.broadcast is not None:
            push = self._shared(e, obs, push)
        out = np.empty((b, n, 2))
        out[..., 0] = v_t * np.cos(dir_t) - rate * arm[..., 1] + push[..., 0]
        out[..., 1] = v_t * np.sin(dir_t) + rate * arm[..., 0] + push[..., 1]
        return out

    def _tangent_aim(self, e: np.ndarray, place: np.ndarray, pose: np.ndarray,
                     reach: float | np.ndarray, chord: np.ndarray) -> np.ndarray:
        """(R, N, 2) from the object's centre to its aim: ``reach`` along the plan's tangent
        from the centre's foot on the plan (the nearer of the two segments of the plan's
        centres that meet at its place), so that on a curve it heads along the plan and
        beside it back towards it (at the angle ``atan(off / reach)``). Where the nearer
        segments have no length (the plan turns on the spot), the look-ahead pose's
        ``chord``."""
        last = self._last[e][:, None]
        centres = self._poses[..., :2]
        ee = e[:, None]
        best_gap = np.full(place.shape, np.inf)
        vec = np.zeros(place.shape + (2,))
        for lo in (np.maximum(place - 1, 0), place):
            hi = np.minimum(lo + 1, last)
            a, b = centres[ee, lo], centres[ee, hi]
            seg = b - a
            length = np.hypot(seg[..., 0], seg[..., 1])
            unit = seg / np.where(length > 1e-9, length, 1.0)[..., None]
            t = np.clip(((pose[..., :2] - a) * unit).sum(-1), 0.0, length)
            foot = a + t[..., None] * unit
            gap = np.hypot(*(pose[..., :2] - foot).transpose(2, 0, 1))
            take = (length > 1e-9) & (gap < best_gap)
            aim = foot + np.asarray(reach)[..., None] * unit - pose[..., :2]
            vec = np.where(take[..., None], aim, vec)
            best_gap = np.where(take, gap, best_gap)
        return np.where(np.isfinite(best_gap)[..., None], vec, chord)

    def _shared(self, e: np.ndarray, obs: Observation, push: np.ndarray) -> np.ndarray:
        """(R, N, 2) each robot's part of the team's pushes: it sends its own, and drives its
        own point's value of the rigid part of the latest delivered pushes, at the robots'
        places as it works them out (its own yaw turning the layout)."""
        every, arms = self._send(e, obs, push)
        n = push.shape[1]
        part = rigid_part(every, arms)  # (R, N_j, N_i, 2)
        return part[:, np.arange(n), np.arange(n)]

    def _send(self, e: np.ndarray, obs: Observation,
              message: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every robot sends its (R, N, width) message; returns robot j's view of the team:
        the latest delivered messages, (R, N_j, N_i, width), every robot alike, and every
        robot's place, (R, N_j, N_i, 2), from its own yaw."""
        steps = np.rint(obs.time_s / self.control_dt_s).astype(np.int64)
        delivered = self.broadcast.step(e, steps, message)
        n = message.shape[1]
        arms = _rotate(obs.yaw[..., None], self._offsets[e][:, None, :, :])
        return np.repeat(delivered[:, None], n, axis=1), arms

    def _barred(self, e: np.ndarray, obs: Observation, push: np.ndarray, v: np.ndarray,
                rate: np.ndarray) -> np.ndarray:
        """(R, N, 2) each robot's command with the barrier: it sends its push and its
        obstacle's bound, and drives its own point's value of the rigid motion nearest its
        own (the object's velocity ``v``, (R, N, 2), and turn ``rate``, (R, N)) plus the
        rigid part of the latest delivered pushes that keeps every delivered bound."""
        d = obs.obstacle_distance
        bearing = obs.obstacle - obs.position
        known = np.isfinite(d) & (d > 0)
        bearing = np.where(known[..., None], bearing / np.where(known, d, 1.0)[..., None], 0.0)
        room = d - np.asarray(self.thresholds, dtype=float)[e][:, None] - self.barrier_margin_m
        message = np.concatenate([push, bearing, room[..., None]], axis=-1)
        every, arms = self._send(e, obs, message)  # (R, N_j, N_i, 5), (R, N_j, N_i, 2)
        n = push.shape[1]
        turn = np.stack([-arms[..., 1], arms[..., 0]], axis=-1)
        wanted = v[:, :, None, :] + rate[..., None, None] * turn + rigid_part(every[..., :2],
                                                                              arms)
        kept = filter_motion(wanted, arms, every[..., 2:4], every[..., 4], self.barrier_rate)
        return kept[:, np.arange(n), np.arange(n)]

    def _heading(self, e: np.ndarray, pose: np.ndarray, time_s: np.ndarray,
                 vec: np.ndarray) -> np.ndarray:
        """(R, N) the direction of the object's travel as each robot sees it: of its own two
        last estimates of the object's centre while that moves faster than
        `HEADING_MIN_SPEED`, else the last such (at first, towards the look-ahead pose)."""
        mem = self._memory
        last, then, held = mem["pose"][e], mem["time"][e], mem["heading"][e]
        dt = time_s[:, None] - then
        step = pose[..., :2] - last
        speed = np.hypot(step[..., 0], step[..., 1]) / np.where(dt > 0, dt, np.inf)
        moving = np.isfinite(speed) & (speed > HEADING_MIN_SPEED)
        start = np.where(np.isnan(held), np.arctan2(vec[..., 1], vec[..., 0]), held)
        heading = np.where(moving, np.arctan2(step[..., 1], step[..., 0]), start)
        mem["pose"][e], mem["time"][e], mem["heading"][e] = pose[..., :2], time_s[:, None], heading
        return heading
