"""Plan following: each robot tracks its own path of the team's plan, on the shared clock.

Every robot holds the same plan (computed from the same map and task) and the episode's
clock, so no messages pass while driving: robot i's reference is its own vertex of the
object at the plan's pose for the current time, and its command is that reference's
velocity plus a proportional pull towards it. The plan is timed so that no robot's reference
moves faster than ``speed_mps``. After the plan's end the reference is the robot's target.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from testbed.control.base import cap_speed
from testbed.control.sensing import Observation
from testbed.planning.lattice import Plan


@dataclass(frozen=True)
class TimedPath:
    """One plan's robot paths with the time at which each sample is reached.

    Attributes:
        t: (M,) times in [s], from 0.
        points: (M, N, 2) robot positions in [m].
        velocity: (M, N, 2) each robot's reference velocity towards the next sample [m/s]
            (0 at the end).
    """

    t: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, plan: Plan, speed_mps: float) -> TimedPath:
        """Time a plan so that its fastest robot moves at ``speed_mps``."""
        pts = plan.robot_paths
        steps = np.diff(pts, axis=0)
        travel = np.hypot(steps[..., 0], steps[..., 1]).max(axis=1)  # (M - 1,)
        dt = travel / speed_mps
        t = np.concatenate([[0.0], np.cumsum(dt)])
        vel = np.zeros_like(pts)
        moving = dt > 0
        vel[:-1][moving] = steps[moving] / dt[moving, None, None]
        return cls(t, pts, vel)

    def at(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) reference positions and (N, 2) velocities at a time."""
        if time_s >= self.t[-1]:
            return self.points[-1], np.zeros_like(self.points[-1])
        k = int(np.searchsorted(self.t, time_s, side="right") - 1)
        span = self.t[k + 1] - self.t[k]
        w = (time_s - self.t[k]) / span if span > 0 else 0.0
        return self.points[k] + w * (self.points[k + 1] - self.points[k]), self.velocity[k]


@dataclass(frozen=True, eq=False)
class PlanFollower:
    """Robots tracking their own paths of one plan per episode (the planner's own runs).

    Attributes:
        paths: One timed plan per episode (row ``obs.episode``).
        gain: Proportional gain of the pull towards the reference [1/s].
        max_speed_mps: Cap of the command [m/s].
    """

    paths: Sequence[TimedPath]
    gain: float = 2.0
    max_speed_mps: float = 3.0
    name: str = "planner"

    def __call__(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) commands: each robot's reference velocity and pull, from its own row."""
        out = np.zeros(obs.position.shape)
        for row, (e, t) in enumerate(zip(obs.episode, obs.time_s, strict=True)):
            ref, vel = self.paths[int(e)].at(float(t))
            out[row] = vel + self.gain * (ref - obs.position[row])
        return cap_speed(out, self.max_speed_mps)
