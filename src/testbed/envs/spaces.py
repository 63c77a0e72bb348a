"""What an agent of the transport environment sees: its own inputs as one vector, with bounds.

Each robot's observation is ten numbers, all its own (the decentralized controllers' inputs):

| index | what | bounds |
| --- | --- | --- |
| 0 | distance to its target, d_t [m] | [0, D] |
| 1 | signed angle from its heading to its target, alpha_t [rad] | [-pi, pi] |
| 2 | distance to its nearest sensed obstacle (cell or map edge), d_o [m] | [0, R] |
| 3 | signed angle from its heading to that obstacle, alpha_o [rad] | [-pi, pi] |
| 4, 5 | its velocity, world frame [m/s] | [-V, V] |
| 6 | its heading, world frame [rad] | [-pi, pi] |
| 7, 8 | its look-ahead point on its path of the team's plan, relative, world frame [m] | [-D, D] |
| 9 | the episode's time over its time limit | [0, 1] |

D is the map's diagonal; R is the sensing range (or D where it is unlimited; beyond the
range nothing is sensed and d_o reads R, alpha_o 0); V is `RUNAWAY_SPEED_FACTOR` times the
robots' speed cap (a faster robot ends the episode as a physics failure). Without a plan,
indices 7 and 8 are 0. Values are clipped to the bounds and given as float32.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from testbed.control.sensing import Observation
from testbed.episodes.runner import RUNAWAY_SPEED_FACTOR

OBS_DIM = 10
FIELDS = ("target_distance", "target_angle", "obstacle_distance", "obstacle_angle", "vx", "vy",
          "heading", "lookahead_dx", "lookahead_dy", "time_fraction")


@dataclass(frozen=True)
class Bounds:
    """The observation's bounds for a map of a given extent, sensing range and speed cap.

    Attributes:
        diagonal_m: D, the map's diagonal [m].
        range_m: R, the sensing range (D where unlimited) [m].
        speed_mps: V, the largest velocity component that does not end the episode [m/s].
    """

    diagonal_m: float
    range_m: float
    speed_mps: float
    low: np.ndarray = field(init=False, repr=False)
    high: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        d, r, v, pi = self.diagonal_m, self.range_m, self.speed_mps, math.pi
        high = np.array([d, pi, r, pi, v, v, pi, d, d, 1.0], dtype=np.float32)
        low = np.array([0.0, -pi, 0.0, -pi, -v, -v, -pi, -d, -d, 0.0], dtype=np.float32)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "low", low)

    @classmethod
    def of(cls, extent_m: tuple[float, float], range_m: float, max_speed_mps: float) -> Bounds:
        """The bounds of a map of ``extent_m`` (x, y) [m], sensing range (inf: unlimited)
        and speed cap."""
        diagonal = float(math.hypot(*extent_m))
        return cls(diagonal, min(range_m, diagonal), RUNAWAY_SPEED_FACTOR * max_speed_mps)


def lookahead(paths: np.ndarray, position: np.ndarray, distance_m: float) -> np.ndarray:
    """(N, 2) each robot's look-ahead point relative to it: the first point of its own path
    (M, N, 2), after the point nearest to it, at least ``distance_m`` from it (else the
    path's end)."""
    gap = paths - position[None]  # (M, N, 2)
    dist = np.hypot(gap[..., 0], gap[..., 1])
    near = np.argmin(dist, axis=0)  # (N,)
    ahead = (dist >= distance_m) & (np.arange(len(paths))[:, None] >= near[None])
    first = np.where(ahead.any(axis=0), np.argmax(ahead, axis=0), len(paths) - 1)
    return gap[first, np.arange(position.shape[0])]


def tilt_deg(quat: np.ndarray) -> float:
    """The larger of |roll| and |pitch| [deg] of a (w, x, y, z) unit quaternion, in the
    3-2-1 sequence of `testbed.sim.rotations.quat_to_rpy` (written out for one quaternion:
    a step's reward needs it fast); NaN for a broken state's."""
    w, x, y, z = (float(v) for v in quat)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return math.degrees(max(abs(roll), abs(pitch)))


def agent_vectors(obs: Observation, row: int, time_fraction: float, ahead: np.ndarray,
                  bounds: Bounds) -> np.ndarray:
    """(N, OBS_DIM) float32: each robot's vector of one episode's row of an observation."""
    d_o = np.where(np.isfinite(obs.obstacle_distance[row]), obs.obstacle_distance[row],
                   bounds.range_m)
    vec = np.column_stack([
        obs.target_distance[row], obs.target_angle[row], d_o, obs.obstacle_angle[row],
        obs.velocity[row, :, 0], obs.velocity[row, :, 1], obs.heading[row],
        ahead[:, 0], ahead[:, 1], np.full(obs.heading.shape[1], time_fraction),
    ])
    vec = np.where(np.isfinite(vec), vec, 0.0)
    return np.clip(vec, bounds.low, bounds.high).astype(np.float32)
