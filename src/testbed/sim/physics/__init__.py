"""Physics backends behind one batched interface: MuJoCo and the paper's kinematic model."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from testbed.sim.physics.base import Backend
    from testbed.sim.world import World

BACKENDS = ("mujoco", "kinematic")


def make_backend(name: str, worlds: Sequence[World], exact_energy: bool = False,
                 energy: bool = True) -> Backend:
    """Create a backend stepping one episode per world, in lockstep.

    Args:
        name: "mujoco" or "kinematic".
        worlds: One world per episode; all with the same team size.
        exact_energy: MuJoCo only: accumulate actuator work every physics step instead of
            once per control step (slower, exact).
        energy: MuJoCo only: False skips the actuator work (reported as NaN).

    Raises:
        ValueError: For an unknown backend name.
    """
    if name == "mujoco":
        from testbed.sim.physics.mujoco import MujocoBackend

        return MujocoBackend(worlds, exact_energy=exact_energy, energy=energy)
    if name == "kinematic":
        from testbed.sim.physics.kinematic import KinematicBackend

        return KinematicBackend(worlds)
    raise ValueError(f"unknown physics backend {name!r} (valid: {', '.join(BACKENDS)})")
