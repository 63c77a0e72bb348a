"""The paper's kinematic model: least-squares rigid-body velocity (Eq. 5), then integration."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from testbed.sim.physics.base import TeamState, team_size
from testbed.sim.rotations import matrix_to_quat
from testbed.sim.world import World


def rigid_body_velocity(offsets_world: np.ndarray, commands: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares planar rigid-body velocity that best matches the robots' commands (Eq. 5).

    Solves ``[1 0 -r_y; 0 1 r_x] [v_x; v_y; w] = u_i`` for all robots at once.

    Args:
        offsets_world: (B, N, 2) robot positions relative to the object centre in [m].
        commands: (B, N, 2) commanded robot velocities in [m/s].

    Returns:
        (v (B, 2) in [m/s], w (B,) in [rad/s]).
    """
    b, n, _ = commands.shape
    a = np.zeros((b, n, 2, 3))
    a[:, :, 0, 0] = 1.0
    a[:, :, 1, 1] = 1.0
    a[:, :, 0, 2] = -offsets_world[..., 1]
    a[:, :, 1, 2] = offsets_world[..., 0]
    a = a.reshape(b, 2 * n, 3)
    rhs = commands.reshape(b, 2 * n)
    ata = np.einsum("bki,bkj->bij", a, a)
    atb = np.einsum("bki,bk->bi", a, rhs)
    sol = np.linalg.solve(ata, atb[..., None])[..., 0]
    return sol[:, :2], sol[:, 2]


class KinematicBackend:
    """B kinematic teams: planar rigid motion, heights and attitude from the terrain geometry.

    Robots rest on the terrain (bilinear height under each robot); the box's attitude is the
    least-squares plane through the robots' contact points, as the paper computes it.
    Energy is not modelled (NaN).
    """

    name = "kinematic"

    def __init__(self, worlds: Sequence[World]) -> None:
        self.n_robots = team_size(worlds)
        self.worlds = list(worlds)
        self.n_episodes = len(worlds)
        dts = {w.scenario.simulation.control_dt_s for w in worlds}
        if len(dts) != 1:
            raise ValueError(f"all worlds in a batch need the same control_dt_s, got "
                             f"{sorted(dts)}")
        self.control_dt = dts.pop()
        self._offsets = np.stack([w.layout.offsets for w in worlds])  # (B, N, 2)
        self._centre = np.zeros((self.n_episodes, 2))
        self._yaw = np.zeros(self.n_episodes)
        self._vel = np.zeros((self.n_episodes, self.n_robots, 2))

    def _offsets_world(self) -> np.ndarray:
        c, s = np.cos(self._yaw)[:, None], np.sin(self._yaw)[:, None]
        ox, oy = self._offsets[..., 0], self._offsets[..., 1]
        return np.stack([c * ox - s * oy, s * ox + c * oy], axis=-1)

    def reset(self) -> TeamState:
        """Put every team at its start pose, at rest."""
        for b, w in enumerate(self.worlds):
            self._centre[b] = (w.layout.start.x, w.layout.start.y)
            self._yaw[b] = w.layout.start.yaw
        self._vel[:] = 0.0
        return self._state()

    def release(self) -> None:
        """Nothing to hand on (the kinematic teams hold only NumPy arrays)."""

    def step(self, commands: np.ndarray, active: np.ndarray) -> TeamState:
        """Advance the active teams by one control period (explicit Euler, as the paper)."""
        r = self._offsets_world()
        v, w = rigid_body_velocity(r, commands)
        act = active.astype(float)
        self._centre += v * (self.control_dt * act)[:, None]
        self._yaw += w * self.control_dt * act
        vel = v[:, None, :] + w[:, None, None] * np.stack([-r[..., 1], r[..., 0]], axis=-1)
        self._vel = np.where(active[:, None, None], vel, self._vel)
        return self._state()

    def _state(self) -> TeamState:
        xy = self._centre[:, None, :] + self._offsets_world()
        ground = np.stack([w.ground.height_at(xy[b]) for b, w in enumerate(self.worlds)])
        failed = ~np.isfinite(ground).all(axis=1)
        ground = np.where(np.isfinite(ground), ground, 0.0)
        radius = np.array([w.scenario.robot.radius_m for w in self.worlds])
        leg = np.array([w.leg_m for w in self.worlds])
        robot_pos = np.concatenate([xy, (ground + radius[:, None])[..., None]], axis=-1)
        rot = _plane_frame(xy, ground, self._yaw)
        box_pos = np.concatenate(
            [self._centre, (ground.mean(axis=1) + radius + leg)[:, None]], axis=-1)
        return TeamState(
            robot_pos=robot_pos,
            robot_vel=self._vel.copy(),
            box_pos=box_pos,
            box_quat=matrix_to_quat(rot),
            failed=failed,
            energy_j=np.full(self.n_episodes, np.nan),
        )


def _plane_frame(xy: np.ndarray, z: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(B, 3, 3) box frames: z along the normal of the least-squares plane through the contact
    points, x along the yaw direction projected onto that plane."""
    b, n, _ = xy.shape
    a = np.concatenate([xy - xy.mean(axis=1, keepdims=True), np.ones((b, n, 1))], axis=-1)
    coef = np.einsum("bik,bk->bi", np.linalg.pinv(a), z)  # min-norm if the points are collinear
    normal = np.stack([-coef[:, 0], -coef[:, 1], np.ones(b)], axis=-1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    heading = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(b)], axis=-1)
    x_axis = heading - np.sum(heading * normal, axis=1, keepdims=True) * normal
    x_axis /= np.linalg.norm(x_axis, axis=1, keepdims=True)
    y_axis = np.cross(normal, x_axis)
    return np.stack([x_axis, y_axis, normal], axis=-1)
