"""The batched physics interface and the team state it reports."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from testbed.sim.world import World


@dataclass(frozen=True)
class TeamState:
    """The state of B episodes' teams after a control step, all in the world frame.

    Attributes:
        robot_pos: (B, N, 3) robot contact-point positions in [m].
        robot_vel: (B, N, 2) robot planar velocities in [m/s].
        box_pos: (B, 3) box centre in [m].
        box_quat: (B, 4) box orientation quaternion (w, x, y, z).
        failed: (B,) bool: the physics became invalid (MuJoCo warning, non-finite state).
        energy_j: (B,) positive actuator work so far in [J] (NaN where not modelled).
        internal_n: (B,) the internal force of the robots' forces on the box at this step
            in [N] (`testbed.sim.internal`; NaN where not modelled), or None.
    """

    robot_pos: np.ndarray
    robot_vel: np.ndarray
    box_pos: np.ndarray
    box_quat: np.ndarray
    failed: np.ndarray
    energy_j: np.ndarray
    internal_n: np.ndarray | None = None


class Backend(Protocol):
    """B episodes stepped in lockstep, one control period per `step` call."""

    name: str
    n_episodes: int
    n_robots: int
    control_dt: float

    def reset(self) -> TeamState:
        """Put every team at its start pose, let it settle, and return the state."""
        ...

    def step(self, commands: np.ndarray, active: np.ndarray) -> TeamState:
        """Apply (B, N, 2) world-frame velocity commands in [m/s] for one control period.

        Episodes where ``active`` is False are not advanced.
        """
        ...

    def release(self) -> None:
        """End of use: the backend may hand its resources on for reuse (no more steps)."""
        ...


def team_size(worlds: Sequence[World]) -> int:
    """The common team size of a batch of worlds.

    Raises:
        ValueError: For an empty batch or one whose worlds' teams differ in size.
    """
    if not worlds:
        raise ValueError("need at least one world")
    n = {w.n_robots for w in worlds}
    if len(n) != 1:
        raise ValueError(f"all worlds in a batch need the same team size, got {sorted(n)}")
    return n.pop()
