"""Decentralized controllers: each robot's command from its own observation only."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from testbed.sensing import Observation


class Controller(Protocol):
    """Maps observations of B x N robots to (B, N, 2) world-frame velocity commands in [m/s].

    Implementations must compute robot (b, i)'s command from row (b, i) of the observation
    alone, so that the team is decentralized.
    """

    name: str

    def __call__(self, obs: Observation) -> np.ndarray:
        """Commands for every robot."""
        ...


def cap_speed(cmd: np.ndarray, max_speed: float | np.ndarray) -> np.ndarray:
    """Scale (..., 2) vectors down to at most max_speed (broadcast over ...) in [m/s]."""
    speed = np.hypot(cmd[..., 0], cmd[..., 1])
    scale = np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))
    return cmd * scale[..., None]


@dataclass(frozen=True)
class APFController:
    """Artificial potential field baseline, tuned by hand.

    Attraction: ``k_att * (target - x)``, capped at ``v_att_max``. Repulsion inside
    ``influence_m`` of the nearest obstacle: ``k_rep (1/d - 1/d0) / d^2`` away from it, plus a
    tangential share ``swirl`` of that magnitude turned towards the side the attraction points
    to (it slides the robot around obstacles rather than into a local minimum). The sum is
    capped at ``v_max``.

    Attributes:
        k_att: Attractive gain in [1/s].
        v_att_max: Cap of the attractive velocity in [m/s].
        k_rep: Repulsive gain in [m^3/s].
        influence_m: Obstacles farther than this are ignored, in [m].
        swirl: Tangential share of the repulsion [-].
        v_max: Cap of the command in [m/s].
    """

    k_att: float = 0.6
    v_att_max: float = 1.0
    k_rep: float = 6.0
    influence_m: float = 5.0
    swirl: float = 1.0
    v_max: float = 4.0
    name: str = "apf"

    def __call__(self, obs: Observation) -> np.ndarray:
        """Commands for every robot, each from its own row of obs."""
        att = cap_speed(self.k_att * (obs.target - obs.position), self.v_att_max)
        d = obs.obstacle_distance
        near = np.isfinite(d) & (d < self.influence_m)
        safe_d = np.where(near, np.maximum(d, 1e-3), 1.0)
        away = np.where(near[..., None], (obs.position - np.nan_to_num(obs.obstacle)), 0.0)
        away /= safe_d[..., None]
        mag = np.where(near, self.k_rep * (1.0 / safe_d - 1.0 / self.influence_m) / safe_d**2, 0.0)
        tangent = np.stack([-away[..., 1], away[..., 0]], axis=-1)
        side = np.sign(np.sum(tangent * att, axis=-1, keepdims=True))
        side = np.where(side == 0, 1.0, side)
        rep = mag[..., None] * (away + self.swirl * side * tangent)
        return cap_speed(att + rep, self.v_max)
