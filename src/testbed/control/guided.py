"""The planner-guided GFS: each robot steers its FIS1 to a look-ahead point of its own path.

Every robot holds the team's plan (the same plan: each computes it from the same map and task;
`testbed.planning.lattice`), so it knows its own path: its vertex of the object along the
plan. While driving it knows only its own position and heading. It tracks how far along its
path it is (the nearest path point within a window ahead of where it was, so that a path
passing near itself does not make it jump), and its FIS1 target is the point ``lookahead_m``
further along; once that reaches the path's end, its target is its real target. FIS2 still
avoids the nearest obstacle. A robot that finds itself more than ``relocate_m`` from its path
finds its place on the whole path again, from where it is, without asking the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from testbed.control.gfs import GFSController
from testbed.control.sensing import Observation, relative_angle

_WINDOW_M = 6.0  # how far ahead along its path a robot looks for its place [m]


@dataclass(frozen=True)
class RobotPaths:
    """One plan's robot paths, with each sample's distance along its robot's path.

    Attributes:
        points: (M, N, 2) robot positions along the plan in [m].
        along: (M, N) distance along each robot's path in [m].
    """

    points: np.ndarray = field(repr=False)
    along: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, points: np.ndarray) -> RobotPaths:
        """From (M, N, 2) sampled robot paths (a plan's ``robot_paths``)."""
        steps = np.diff(points, axis=0)
        seg = np.hypot(steps[..., 0], steps[..., 1])
        return cls(points, np.concatenate([np.zeros((1, points.shape[1])),
                                           np.cumsum(seg, axis=0)]))


@dataclass(frozen=True, eq=False)
class GuidedGFS:
    """A GFS whose robots steer to look-ahead points of their own paths of a plan.

    Attributes:
        gfs: The fuzzy controller (FIS1 and FIS2, one genome or one per episode).
        paths: One plan's robot paths per episode (row ``obs.episode``).
        lookahead_m: How far ahead along its path a robot's FIS1 target is, in [m]. The
            default, 4 m, was chosen on the training maps with the shipped genome: at 8 m
            the robots cut corners, and on train-2 one came within the threshold.
        relocate_m: Farther than this from its path, a robot finds its place anew, in [m].
    """

    gfs: GFSController
    paths: Sequence[RobotPaths]
    lookahead_m: float = 4.0
    relocate_m: float = 3.0
    name: str = "gfs-guided"
    _place: dict = field(default_factory=dict, repr=False)  # (episode) -> (N,) sample index

    def targets(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) every robot's FIS1 target, from its own position and path."""
        out = np.empty(obs.position.shape)
        for row, e in enumerate(obs.episode):
            path = self.paths[int(e)]
            place = self._place.setdefault(int(e), np.zeros(path.points.shape[1], dtype=int))
            for i in range(path.points.shape[1]):
                place[i] = self._locate(path, i, place[i], obs.position[row, i])
                goal = path.along[place[i], i] + self.lookahead_m
                k = min(int(np.searchsorted(path.along[:, i], goal)), len(path.along) - 1)
                out[row, i] = path.points[k, i]
        return out

    def _locate(self, path: RobotPaths, i: int, at: int, pos: np.ndarray) -> int:
        """Robot i's place on its path: the nearest sample in a window ahead of ``at``, or on
        the whole path when that is farther than ``relocate_m`` (never behind ``at``'s
        window start: progress only grows, unless the robot is lost)."""
        along = path.along[:, i]
        end = int(np.searchsorted(along, along[at] + _WINDOW_M, side="right"))
        pts = path.points[at:end, i]
        gap = np.hypot(pts[:, 0] - pos[0], pts[:, 1] - pos[1])
        j = int(gap.argmin())
        if gap[j] <= self.relocate_m:
            return at + j
        whole = np.hypot(path.points[:, i, 0] - pos[0], path.points[:, i, 1] - pos[1])
        return int(whole.argmin())

    def __call__(self, obs: Observation) -> np.ndarray:
        """(B, N, 2) commands: the GFS on each robot's observation with its guided target."""
        tgt = self.targets(obs)
        vec = tgt - obs.position
        guided = Observation(**{**obs.__dict__, "target": tgt,
                                "target_distance": np.hypot(vec[..., 0], vec[..., 1]),
                                "target_angle": relative_angle(obs.heading, vec)})
        return self.gfs(guided)
