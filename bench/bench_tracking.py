"""Benchmark: how far the rigid steering's robots stray from their paths round a curve.

Run: ``python bench/bench_tracking.py [--controller FILE] [--radii 3 5 8 12 50]``.

A plan on open ground: 10 m straight, a quarter circle of each radius, 15 m straight, the
2 m box's yaw turning with its travel. The rigid steering (`testbed.control.rigid`) of a
controller file's genome and look-ahead drives it with no obstacle heeded; the box moves as
the least-squares rigid motion of its robots' commands (the kinematic model's
`rigid_body_velocity`), 0.1 s a step.
Printed for each radius, aiming at the chord to the look-ahead pose and along the plan's
tangent (``tangent_aim``): the farthest any robot gets from its own path
(`RobotPaths.off_path`), the 90th
percentile over the steps of the farthest robot's distance, and the time to the end. Pure
pursuit's chord cuts a curve of radius r by about lookahead ** 2 / (2 r).
"""

from __future__ import annotations

import argparse

import numpy as np

from testbed.control.files import load_controller
from testbed.control.guided import RobotPaths
from testbed.control.rigid import RigidGFS
from testbed.control.sensing import Observation
from testbed.planning.local import robot_paths
from testbed.sim.physics.kinematic import rigid_body_velocity

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
DT_S = 0.1


def arc_poses(radius: float, step_m: float = 0.1) -> np.ndarray:
    """(M, 3) poses: 10 m along x, a quarter circle of ``radius`` to the left, 15 m along y."""
    s1 = np.arange(0.0, 10.0, step_m)
    th = np.arange(0.0, np.pi / 2, step_m / radius)
    s3 = np.arange(step_m, 15.0, step_m)
    return np.vstack([
        np.column_stack([s1, 0 * s1, 0 * s1]),
        np.column_stack([10 + radius * np.sin(th), radius * (1 - np.cos(th)), th]),
        np.column_stack([10 + radius + 0 * s3, radius + s3, np.full_like(s3, np.pi / 2)])])


def _observe(pos: np.ndarray, vel: np.ndarray, yaw: float, time_s: float) -> Observation:
    n = len(pos)
    z = np.zeros((1, n))
    far = np.full((1, n), 50.0)
    return Observation(position=pos[None], velocity=vel[None],
                       heading=np.arctan2(vel[:, 1], vel[:, 0])[None], target=pos[None],
                       target_distance=z, target_angle=z, obstacle=pos[None],
                       obstacle_distance=far, obstacle_angle=z, cell_distance=far,
                       episode=np.zeros(1, dtype=int), time_s=np.full(1, time_s),
                       yaw=np.full((1, n), yaw))


def drive(ctrl: RigidGFS, poses: np.ndarray, paths: RobotPaths,
          max_steps: int = 2000) -> tuple[float, float, float]:
    """(largest, p90 of the farthest robot's distance from its own path [m], time [s]): the
    box moving as the kinematic model moves it (`rigid_body_velocity`, Euler steps)."""
    centre, yaw = poses[0, :2].copy(), float(poses[0, 2])
    vel = np.zeros_like(SQUARE)
    worst = []
    for k in range(max_steps):
        pos = robot_paths(np.array([[*centre, yaw]]), SQUARE)[0]
        cmd = ctrl(_observe(pos, vel, yaw, k * DT_S))[0]
        arm = pos - centre
        v, w = rigid_body_velocity(arm[None], cmd[None])
        vel = v + w[:, None] * np.stack([-arm[:, 1], arm[:, 0]], axis=-1)
        centre, yaw = centre + DT_S * v[0], yaw + DT_S * float(w[0])
        moved = robot_paths(np.array([[*centre, yaw]]), SQUARE)
        worst.append(float(paths.off_path(moved).max()))
        if np.hypot(*(centre - poses[-1, :2])) < 0.1:
            break
    w = np.array(worst)
    return float(w.max()), float(np.percentile(w, 90)), (k + 1) * DT_S


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="models/controller_guided_replanning.json")
    parser.add_argument("--radii", type=float, nargs="+", default=[3.0, 5.0, 8.0, 12.0, 50.0])
    args = parser.parse_args()
    ctrl, _ = load_controller(args.controller)
    look = ctrl.guidance.lookahead_m
    print(f"look-ahead {look} m; largest / p90 off the path [m], time [s]")
    print("| radius [m] | chord | tangent | pure pursuit's cut |")
    print("| --- | --- | --- | --- |")
    for r in args.radii:
        poses = arc_poses(r)
        paths = RobotPaths.of(robot_paths(poses, SQUARE), spacing_m=1.0)
        cells = []
        for tangent in (False, True):
            steer = RigidGFS(ctrl.gfs, [paths], [SQUARE], lookahead_m=look, heed_within_m=0.0,
                             tangent_aim=tangent)
            cells.append("{:.3f} / {:.3f}, {:.1f}".format(*drive(steer, poses, paths)))
        print(f"| {r:g} | {cells[0]} | {cells[1]} | {look ** 2 / (2 * r):.3f} |")


if __name__ == "__main__":
    main()
