"""Each robot's own inputs (paper Eqs. 6-7): distance and angle to its target and nearest obstacle.

The nearest obstacle is the nearest point of the obstacle region: of a non-traversable cell
(a dx-by-dy rectangle, not its centre) or of the map's edge, whichever is nearer
(`testbed.terrain.clearance`, exact at any cell size). The collision rule reads the same
distance (and along each move between control steps), so that what a robot senses and what
ends its episode agree; the distance to the cells alone is kept beside it.

A world with a sensing range (`[sensing] range_m`) shows each robot the obstacle region only
within that distance of itself: farther, it sees no obstacle (distance inf, the obstacle at
its own position, angle 0), as on a map without obstacles. The true distance is kept beside
it, for the collision rule.

Angles are signed, in (-pi, pi], measured counter-clockwise from the robot's heading rho to
the relative position vector. The paper's arccos form is the absolute value of this angle.
The heading is the direction of the robot's measured velocity while it moves faster than
`HEADING_MIN_SPEED`; at rest the robot keeps its last heading, and at the start of an
episode (at rest) its heading points at its own target.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from testbed.sim.physics.base import TeamState
from testbed.sim.world import World
from testbed.terrain.clearance import ClearanceField

HEADING_MIN_SPEED = 0.05  # below this speed the heading is held [m/s]


@dataclass(frozen=True)
class Observation:
    """Per-robot inputs for B episodes of N robots; every array is (B, N, ...).

    Attributes:
        position: (B, N, 2) robot position in [m].
        velocity: (B, N, 2) robot velocity in [m/s].
        heading: (B, N) heading rho in [rad].
        target: (B, N, 2) the point the robot steers to (its target, or a moving waypoint).
        target_distance: (B, N) d_t in [m].
        target_angle: (B, N) signed alpha_t in [rad].
        obstacle: (B, N, 2) nearest point of an obstacle cell or of the map's edge in [m]
            (the robot's own position when it stands on a cell or beyond the edge, or when
            that point is beyond its sensing range).
        obstacle_distance: (B, N) d_o, the distance to that point, in [m] (inf beyond the
            sensing range).
        obstacle_angle: (B, N) signed alpha_o in [rad] (0 at distance 0 or beyond the range).
        cell_distance: (B, N) distance to the nearest point of a non-traversable cell in [m]
            (0 on a cell, inf on a map without obstacles or beyond the sensing range).
        episode: (B,) index of each row's episode in the whole batch (rows may be a subset,
            e.g. only the episodes still running); controllers with per-episode parameters
            use it to pick theirs.
        time_s: (B,) the episode's time in [s] (every robot has a clock; a plan-following
            controller reads it).
        target_error: (B, N, 2) or None: the error an injected fault put on the target's
            distance [m] and angle [rad] (`testbed.episodes.faults`); None without one.
        true_distance: (B, N) the distance to the nearest point of the obstacle region
            whatever the sensing range, in [m]: the collision rule's (`Sensor` always sets
            it; the very array ``obstacle_distance`` is where the range is unlimited).
        yaw: (B, N) the robot's own yaw in [rad], from its attitude sensor: a welded robot
            turns with the object, so it is the object's yaw (the heading of the object
            frame's x axis in the plane); `Sensor` always sets it, None where an
            observation is built without it.
    """

    position: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    target: np.ndarray
    target_distance: np.ndarray
    target_angle: np.ndarray
    obstacle: np.ndarray
    obstacle_distance: np.ndarray
    obstacle_angle: np.ndarray
    cell_distance: np.ndarray
    episode: np.ndarray
    time_s: np.ndarray
    target_error: np.ndarray | None = None
    true_distance: np.ndarray | None = None
    yaw: np.ndarray | None = None

    def subset(self, rows: np.ndarray) -> Observation:
        """The observation of some episodes only (rows of the batch)."""
        return Observation(**{k: None if v is None else v[rows]
                              for k, v in self.__dict__.items()})


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def relative_angle(heading: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Signed angle from the heading to vec (..., 2); 0 for a zero vector (no direction: a
    map without obstacles, a robot exactly on its target)."""
    x, y = vec[..., 0], vec[..., 1]
    return np.where((x == 0.0) & (y == 0.0), 0.0, wrap_angle(np.arctan2(y, x) - heading))


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """(B,) the yaw of (B, 4) quaternions (w, x, y, z): the heading of the body's x axis
    projected on the plane, in [rad]."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
    return np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


class Sensor:
    """Computes observations for a batch, keeping each robot's heading between steps."""

    def __init__(self, worlds: Sequence[World]) -> None:
        self.worlds = list(worlds)
        self.clearance = ClearanceField([w.tmap for w in self.worlds])
        self.heading: np.ndarray | None = None
        # (B,) each episode's sensing range [m] (inf: unlimited)
        self.range_m = np.array([getattr(w, "sensing_range_m", np.inf) for w in self.worlds],
                                dtype=float)

    def observe(self, state: TeamState, targets: np.ndarray,
                rows: np.ndarray | None = None, time_s: float = 0.0) -> Observation:
        """Inputs of every robot from its own state.

        Args:
            state: The team state of the whole batch.
            targets: (B, N, 2) each robot's current target point in [m].
            rows: Optional sorted episode indices to observe (the episodes still running);
                the observation then covers only them (``episode`` says which), and only
                their headings are updated. Each row's values are the same either way.
            time_s: The episodes' time in [s].
        """
        pos = state.robot_pos[..., :2]
        vel = state.robot_vel
        if self.heading is None:
            tvec0 = targets - pos
            self.heading = np.arctan2(tvec0[..., 1], tvec0[..., 0])
        if rows is None:
            rows = np.arange(pos.shape[0])
        else:
            pos, vel, targets = pos[rows], vel[rows], targets[rows]
        tvec = targets - pos
        speed = np.hypot(vel[..., 0], vel[..., 1])
        moving_heading = np.arctan2(vel[..., 1], vel[..., 0])
        heading = np.where(speed > HEADING_MIN_SPEED, moving_heading, self.heading[rows])
        self.heading[rows] = heading
        obs_pos, true_dist, cell_dist = self.clearance.sense(pos, rows)
        obs_pos, obs_dist, cell_dist = self._within_range(pos, obs_pos, true_dist, cell_dist,
                                                          rows)
        ovec = obs_pos - pos
        return Observation(
            position=pos,
            velocity=vel,
            heading=heading,
            target=targets,
            target_distance=np.hypot(tvec[..., 0], tvec[..., 1]),
            target_angle=relative_angle(heading, tvec),
            obstacle=obs_pos,
            obstacle_distance=obs_dist,
            obstacle_angle=relative_angle(heading, ovec),
            cell_distance=cell_dist,
            episode=rows,
            time_s=np.full(rows.shape, float(time_s)),
            true_distance=true_dist,
            yaw=np.repeat(yaw_of(state.box_quat[rows])[:, None], pos.shape[1], axis=1),
        )

    def _within_range(self, pos: np.ndarray, obs_pos: np.ndarray, dist: np.ndarray,
                      cell_dist: np.ndarray, rows: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What each robot senses of the nearest obstacle point, its distance and the cells'
        distance: beyond its episode's range, no obstacle (its own position, inf, inf)."""
        reach = self.range_m[rows][:, None]  # (B, 1)
        if not np.isfinite(reach).any():
            return obs_pos, dist, cell_dist
        beyond = dist > reach
        return (np.where(beyond[..., None], pos, obs_pos), np.where(beyond, np.inf, dist),
                np.where(cell_dist > reach, np.inf, cell_dist))
