"""The artificial-potential-field baseline, tuned by hand."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.control.base import cap_speed
from testbed.control.sensing import Observation
from testbed.errors import finite_number

APF_PARAMETERS = ("k_att", "v_att_max", "k_rep", "influence_m", "margin_m", "swirl",
                  "goal_radius_m", "v_max")
APF_MIN_GAP_M = 0.05  # the repulsion's distance s is floored here, so s0 must be larger


@dataclass(frozen=True)
class APFController:
    """Artificial potential field baseline, tuned by hand.

    Attraction: ``k_att * (target - x)``, capped at ``v_att_max``. Repulsion inside
    ``influence_m`` of the nearest obstacle: ``k_rep (1/s - 1/s0) / s^2`` away from it, with
    ``s = d - margin_m`` the distance left before the margin (``s0`` at the influence edge), plus a
    tangential share ``swirl`` of that magnitude, always turning the same way (counter-clockwise
    about the obstacle, so every robot of the rigid team agrees on the side; it slides the team
    around obstacles rather than into a local minimum). Near its target
    the repulsion fades linearly to zero over ``goal_radius_m`` (so that a target close to an
    obstacle stays reachable, Ge & Cui 2000). The sum is capped at ``v_max``.

    Attributes:
        k_att: Attractive gain in [1/s].
        v_att_max: Cap of the attractive velocity in [m/s].
        k_rep: Repulsive gain in [m^3/s].
        influence_m: Obstacles farther than this are ignored, in [m].
        margin_m: Distance at which the repulsion becomes unbounded, in [m].
        swirl: Tangential share of the repulsion [-].
        goal_radius_m: Repulsion fades out within this distance of the target, in [m].
        v_max: Cap of the command in [m/s].
    """

    k_att: float = 0.6
    v_att_max: float = 1.0
    k_rep: float = 1.0
    influence_m: float = 4.0
    margin_m: float = 0.8
    swirl: float = 0.8
    goal_radius_m: float = 3.0
    v_max: float = 4.0
    name: str = "apf"

    def __post_init__(self) -> None:
        for k in APF_PARAMETERS:
            v = finite_number(getattr(self, k))
            if v is None or v < 0:
                raise ValueError(f"APF parameter {k!r} must be a finite number >= 0, got "
                                 f"{getattr(self, k)!r}")
        if self.goal_radius_m <= 0:
            raise ValueError(f"APF 'goal_radius_m' must be > 0, got {self.goal_radius_m}")
        if self.influence_m <= self.margin_m + APF_MIN_GAP_M:
            raise ValueError(f"APF 'influence_m' ({self.influence_m:g}) must exceed 'margin_m' "
                             f"({self.margin_m:g}) by more than {APF_MIN_GAP_M:g} m")

    def __call__(self, obs: Observation) -> np.ndarray:
        """Commands for every robot, each from its own row of obs."""
        att = cap_speed(self.k_att * (obs.target - obs.position), self.v_att_max)
        d = obs.obstacle_distance
        near = np.isfinite(d) & (d < self.influence_m)
        safe_d = np.where(near, np.maximum(d, 1e-3), 1.0)
        away = np.where(near[..., None], (obs.position - np.nan_to_num(obs.obstacle)), 0.0)
        away /= safe_d[..., None]
        s = np.maximum(safe_d - self.margin_m, APF_MIN_GAP_M)
        s0 = self.influence_m - self.margin_m
        mag = np.where(near, self.k_rep * (1.0 / s - 1.0 / s0) / s**2, 0.0)
        tangent = np.stack([away[..., 1], -away[..., 0]], axis=-1)  # clockwise about the robot
        fade = np.clip(obs.target_distance / self.goal_radius_m, 0.0, 1.0)
        rep = (mag * fade)[..., None] * (away + self.swirl * tangent)
        return cap_speed(att + rep, self.v_max)
