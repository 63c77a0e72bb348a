"""An episode's outcome and time histories, and the stall rule that ends one early."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from testbed.sim.rotations import quat_to_rpy

# "halted": the team stopped itself, its planner finding no way to its targets on what it knows
REASONS = ("success", "collision", "out_of_map", "timeout", "physics", "stalled", "halted")


@dataclass(frozen=True)
class StallRule:
    """End an episode early ("stalled") when, over the last `window_s`, the team's centre
    moved less than `distance_m`, or (with `progress_m`) came less than `progress_m` closer
    to the centre of the team's targets (or, closer than 2 `progress_m`, did not halve that
    distance).

    Meant for training, where stuck or wandering teams would otherwise run to the time limit.
    """

    window_s: float = 20.0
    distance_m: float = 0.05
    progress_m: float | None = None


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's outcome and time histories (T samples, the last at the end).

    Attributes:
        scenario: Scenario name.
        physics: Backend name.
        reason: One of REASONS.
        time_s: Episode time at the end in [s].
        t: (T,) sample times in [s].
        robot_pos: (T, N, 3) robot positions in [m].
        commands: (T, N, 2) commands applied after each sample in [m/s] (0 at the end).
        box_pos: (T, 3) box centre in [m].
        box_quat: (T, 4) box orientation (w, x, y, z).
        obstacle_distance: (T, N) each robot's distance to the obstacle region (the nearest
            point of an obstacle cell or of the map's edge), the least along its move since
            the last sample where that move came near the threshold, in [m]: what the
            collision rule reads (`testbed.episodes.runner.swept_distance`).
        target_distance: (T, N) each robot's distance to its target in [m].
        energy_j: (T,) cumulative positive actuator work in [J] (NaN if not modelled).
        internal_force_n: (T,) the internal force of the robots' forces on the box at each
            sample in [N] (`testbed.sim.internal`; NaN where not modelled), or None.
        link: What the team's modelled link carried and how the team re-planned (a
            controller whose robots share what they sense, `testbed.control.replanning`), or
            None where nothing passes between the robots.
    """

    scenario: str
    physics: str
    reason: str
    time_s: float
    t: np.ndarray = field(repr=False)
    robot_pos: np.ndarray = field(repr=False)
    commands: np.ndarray = field(repr=False)
    box_pos: np.ndarray = field(repr=False)
    box_quat: np.ndarray = field(repr=False)
    obstacle_distance: np.ndarray = field(repr=False)
    target_distance: np.ndarray = field(repr=False)
    energy_j: np.ndarray = field(repr=False)
    link: dict | None = field(default=None, repr=False)
    internal_force_n: np.ndarray | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        """Every robot reached its target together."""
        return self.reason == "success"

    @property
    def collided(self) -> bool:
        """A robot came within the collision threshold of an obstacle or the map's edge, or
        left the map."""
        return self.reason in ("collision", "out_of_map")

    @property
    def rpy(self) -> np.ndarray:
        """(T, 3) box roll, pitch, yaw (3-2-1 Euler) in [rad], from the simulated body."""
        return quat_to_rpy(self.box_quat)

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """The histories as arrays for ``numpy.savez``."""
        return {
            "t": self.t, "robot_pos": self.robot_pos, "commands": self.commands,
            "box_pos": self.box_pos, "box_quat": self.box_quat, "box_rpy": self.rpy,
            "obstacle_distance": self.obstacle_distance,
            "target_distance": self.target_distance, "energy_j": self.energy_j,
            **({} if self.internal_force_n is None else
               {"internal_force_n": self.internal_force_n}),
            "reason": np.array(self.reason), "scenario": np.array(self.scenario),
            "physics": np.array(self.physics),
        }
