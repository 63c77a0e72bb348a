"""A planned motion of the rigid team: its poses, its robots' paths and what it keeps to."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Plan:
    """A planned motion of the rigid team.

    Attributes:
        poses: (K, 3) object poses (x, y, yaw) from the start pose to the goal pose, each
            reached from the one before by a straight move that turns uniformly.
        robot_paths: (M, N, 2) every robot's positions along the plan, sampled finely.
        length_m: The sum over robots of their path lengths, in [m].
        lattice_length_m: The same before straightening, in [m].
        clearance_m: The clearance the plan was made for, in [m].
        soft_m: The width of the band beyond the clearance that the plan avoids, in [m].
        min_clearance_m: The smallest exact distance of a sampled robot position to an
            obstacle or the map's edge (more than ``clearance_m``, unless a lattice move the
            straightening kept dips between its checked quarters), in [m].
        max_tilt_deg: The largest static tilt of the object (the larger of |roll| and
            |pitch|, `testbed.planning.tilt`) at the sampled robot positions, in [deg]; NaN
            for a plan made without an elevation map.
        tilt_limit_deg: The tilt limit the plan kept below where it could (less its
            margin), in [deg]; NaN for a plan that did not weigh the tilt.
    """

    poses: np.ndarray = field(repr=False)
    robot_paths: np.ndarray = field(repr=False)
    length_m: float
    lattice_length_m: float
    clearance_m: float
    min_clearance_m: float
    soft_m: float = 0.0
    max_tilt_deg: float = math.nan
    tilt_limit_deg: float = math.nan
