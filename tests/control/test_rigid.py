"""Rigid steering: every robot drives its own vertex of one rigid motion, from its own state."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.guided import GuidedGFS, RobotPaths
from testbed.control.rigid import MAX_YAW_RATE, RigidGFS, plan_poses
from testbed.control.sensing import Observation, yaw_of
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.guide import Guidance
from testbed.planning.local import robot_paths
from testbed.sim.internal import internal_force

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # a 2 m box


def _gfs():
    """The shipped reactive GFS (the genome these tests steer)."""
    return load_controller(str(reactive_controller_path()))[0]


def _turning_paths() -> tuple[np.ndarray, RobotPaths]:
    """The object drives 20 m along x, turning from yaw 0 to pi / 2 over its second half."""
    t = np.linspace(0.0, 1.0, 81)
    poses = np.column_stack([20.0 * t, np.zeros_like(t), np.clip(2 * t - 1, 0, 1) * np.pi / 2])
    return poses, RobotPaths.of(robot_paths(poses, SQUARE))


def _obs(pose: np.ndarray, time_s: float = 0.0, offsets: np.ndarray = SQUARE,
         far: float = 50.0) -> Observation:
    """Every robot of an object at a pose (x, y, yaw), at rest, no obstacle within ``far``."""
    pos = robot_paths(pose[None], offsets)[0]
    n = len(pos)
    z = np.zeros((1, n))
    return Observation(position=pos[None], velocity=np.zeros((1, n, 2)), heading=z,
                       target=pos[None], target_distance=z, target_angle=z,
                       obstacle=pos[None], obstacle_distance=np.full((1, n), far),
                       obstacle_angle=z, cell_distance=np.full((1, n), far),
                       episode=np.zeros(1, dtype=int), time_s=np.full(1, time_s),
                       yaw=np.full((1, n), pose[2]))


def _rigid_fit(points: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The least-squares rigid motion (v, w about the points' mean) of (N, 2) velocities at
    (N, 2) points: v, w and the largest residual."""
    r = points - points.mean(axis=0)
    a = np.zeros((2 * len(r), 3))
    a[0::2, 0], a[1::2, 1] = 1.0, 1.0
    a[0::2, 2], a[1::2, 2] = -r[:, 1], r[:, 0]
    x, *_ = np.linalg.lstsq(a, velocity.ravel(), rcond=None)
    return x[:2], float(x[2]), float(np.abs(a @ x - velocity.ravel()).max())


def test_plan_poses_recover_the_poses_the_robot_paths_were_made_from() -> None:
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-50, 50, (40, 2)), rng.uniform(-np.pi, np.pi, 40)])
    offsets = SQUARE + np.array([0.7, -0.3])  # an origin off the robots' centre
    got = plan_poses(robot_paths(poses, offsets), offsets)
    np.testing.assert_allclose(got[:, :2], poses[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (got[:, 2] - poses[:, 2]))), 0.0,
                               atol=1e-12)


def test_the_yaw_of_a_tilted_body_is_its_x_axis_heading_as_scipy_gives_it() -> None:
    rng = np.random.default_rng(4)
    rot = Rotation.from_euler("ZYX", np.column_stack([rng.uniform(-np.pi, np.pi, 50),
                                                      rng.uniform(-0.2, 0.2, (50, 2))]))
    x_axis = rot.apply([1.0, 0.0, 0.0])
    wxyz = np.roll(rot.as_quat(), 1, axis=1)  # scipy gives (x, y, z, w)
    np.testing.assert_allclose(yaw_of(wxyz), np.arctan2(x_axis[:, 1], x_axis[:, 0]),
                               atol=1e-12)


def test_every_robot_works_out_the_same_object_pose_from_its_own_state() -> None:
    _, paths = _turning_paths()
    ctrl = RigidGFS(_gfs(), [paths], [SQUARE])
    pose = np.array([3.0, -0.4, 0.3])
    est = ctrl.object_pose(_obs(pose))[0]
    np.testing.assert_allclose(est, np.repeat(pose[None], 4, axis=0), atol=1e-12)


def test_off_the_plan_and_turned_the_commands_are_one_rigid_motion() -> None:
    """Off its path and turned the wrong way, with no obstacle heeded, every robot drives its
    vertex of one rigid motion: no internal part at all (`testbed.sim.internal`, the
    commands taken as forces), a forward speed, and a turn back towards the plan's yaw. The
    robot-level guided GFS on the same paths does not move rigidly."""
    _, paths = _turning_paths()
    pose = np.array([4.0, 0.8, -0.4])
    obs = _obs(pose)
    cmd = RigidGFS(_gfs(), [paths], [SQUARE], lookahead_m=4.0)(obs)[0]
    v, w, residual = _rigid_fit(obs.position[0], cmd)
    assert residual < 1e-9
    assert internal_force(cmd, obs.position[0]) < 1e-9
    assert v[0] > 0.1 and 0 < w <= MAX_YAW_RATE
    own = GuidedGFS(_gfs(), [paths], lookahead_m=4.0)(obs)[0]
    assert internal_force(own, obs.position[0]) > 1e-3


def test_a_robots_command_moves_only_with_its_own_state_and_sensing() -> None:
    """Change the other robots' positions, yaws and sensing: robot 0's command is the same
    to the last bit (every robot keeps its own memory of the object's travel too)."""
    _, paths = _turning_paths()
    a = RigidGFS(_gfs(), [paths], [SQUARE], heed_within_m=3.0)
    b = RigidGFS(_gfs(), [paths], [SQUARE], heed_within_m=3.0)
    for k, pose in enumerate([np.array([2.0, 0.3, 0.1]), np.array([2.4, 0.3, 0.12])]):
        obs = _obs(pose, time_s=0.1 * k, far=2.0)
        other = {**obs.__dict__}
        for key in ("position", "obstacle", "velocity"):
            other[key] = obs.__dict__[key].copy()
            other[key][0, 1:] += 0.7
        for key in ("yaw", "heading", "obstacle_distance", "obstacle_angle"):
            other[key] = obs.__dict__[key].copy()
            other[key][0, 1:] += 0.5
        ca, cb = a(obs), b(Observation(**other))
        np.testing.assert_array_equal(ca[0, 0], cb[0, 0])
        assert not np.array_equal(ca[0, 1:], cb[0, 1:])


def test_fis2_heeds_only_an_obstacle_within_heed_within_m() -> None:
    """With heed_within_m = 1.5 an obstacle 2 m away leaves the rigid motion alone; at 1 m
    FIS2 pushes each robot away from it (the reactive genome's FIS2 pushes at both)."""
    _, paths = _turning_paths()
    pose = np.array([4.0, 0.0, 0.0])
    ref = RigidGFS(_gfs(), [paths], [SQUARE], heed_within_m=1.5)(_obs(pose))[0]
    for far, pushed in ((2.0, False), (1.0, True)):
        obs = _obs(pose, far=far)
        obs = Observation(**{**obs.__dict__, "obstacle_angle": np.full((1, 4), np.pi / 2)})
        cmd = RigidGFS(_gfs(), [paths], [SQUARE], heed_within_m=1.5)(obs)[0]
        assert np.allclose(cmd, ref) != pushed
        free = RigidGFS(_gfs(), [paths], [SQUARE])(obs)[0]  # no bound: FIS2 always pushes
        assert not np.allclose(free, ref)
    _, residual = _rigid_fit(obs.position[0], ref)[1:]
    assert residual < 1e-9


def test_the_direction_of_travel_comes_from_the_robots_own_successive_poses() -> None:
    """At first a robot takes the object's travel to point at the look-ahead pose; once its
    own two estimates of the object's centre are apart by more than the heading speed, it
    is their direction; at rest it holds it."""
    _, paths = _turning_paths()
    ctrl = RigidGFS(_gfs(), [paths], [SQUARE])
    pose = np.array([2.0, 1.0, 0.0])
    first = ctrl._heading(np.zeros(1, dtype=int), ctrl.object_pose(_obs(pose)),
                          np.zeros(1), np.array([[[4.0, -1.0]] * 4]))
    np.testing.assert_allclose(first, np.arctan2(-1.0, 4.0))
    moved = ctrl._heading(np.zeros(1, dtype=int), ctrl.object_pose(_obs(pose + [0.1, 0.1, 0])),
                          np.full(1, 0.1), np.zeros((1, 4, 2)))
    np.testing.assert_allclose(moved, np.pi / 4)
    held = ctrl._heading(np.zeros(1, dtype=int), ctrl.object_pose(_obs(pose + [0.1, 0.1, 0])),
                         np.full(1, 0.2), np.zeros((1, 4, 2)))
    np.testing.assert_allclose(held, np.pi / 4)


def test_a_new_plan_takes_the_places_and_memory_of_the_old() -> None:
    _, paths = _turning_paths()
    old = RigidGFS(_gfs(), [paths, paths], [SQUARE, SQUARE])
    two = Observation(**{k: None if v is None else np.concatenate([v, v])
                         for k, v in _obs(np.array([9.0, 0.0, 0.2])).__dict__.items()})
    two = Observation(**{**two.__dict__, "episode": np.arange(2)})
    old(two)
    new = RigidGFS(_gfs(), [paths, paths], [SQUARE, SQUARE])
    new.follow_on(old, [1])
    assert new._place[0].tolist() == old._place[0].tolist() and old._place[0, 0] > 0
    assert new._place[1].tolist() == [0, 0, 0, 0]
    np.testing.assert_array_equal(new._memory["heading"], old._memory["heading"])


@pytest.mark.parametrize("value", ["yes", 1])
def test_guidance_refuses_a_rigid_that_is_not_true_or_false(value: object) -> None:
    with pytest.raises(ValueError, match="'rigid' must be true or false"):
        Guidance(rigid=value)  # type: ignore[arg-type]


def test_guidance_refuses_a_negative_heed_within() -> None:
    with pytest.raises(ValueError, match="'heed_within_m' must be a finite number >= 0"):
        Guidance(heed_within_m=-1.0)


def test_rigid_steering_takes_the_team_through_a_gap_and_turns_it_to_its_goal(
        gap_world) -> None:  # noqa: ANN001
    """A wall with a gap off the straight line, the target turned a quarter: the rigid
    steering gets every robot to its target without a collision, on the plan."""
    world, plan = gap_world([[24, 7], [24, 9], [26, 9], [26, 7]])
    ctrl = RigidGFS(_gfs(), [RobotPaths.of(plan.robot_paths)], [world.layout.offsets],
                    heed_within_m=1.5)
    m = episode_metrics(run_episode(world, ctrl, "kinematic"), world)
    assert m.success and m.min_obstacle_distance_m > 1.0, m.reason
