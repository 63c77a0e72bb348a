"""The controller protocol: each robot's command from its own observation only."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from testbed.control.sensing import Observation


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
