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
from testbed.sim.physics.kinematic import rigid_body_velocity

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


def _arc_paths(radius: float) -> tuple[np.ndarray, RobotPaths]:
    """The object drives 10 m along x, a quarter circle of ``radius`` to the left (its yaw
    turning with its travel) and 15 m along y, in 0.1 m steps."""
    ds = 0.1
    s1 = np.arange(0.0, 10.0, ds)
    th = np.arange(0.0, np.pi / 2, ds / radius)
    s3 = np.arange(ds, 15.0, ds)
    poses = np.vstack([
        np.column_stack([s1, 0 * s1, 0 * s1]),
        np.column_stack([10 + radius * np.sin(th), radius * (1 - np.cos(th)), th]),
        np.column_stack([10 + radius + 0 * s3, radius + s3, np.full_like(s3, np.pi / 2)])])
    return poses, RobotPaths.of(robot_paths(poses, SQUARE))


class _Pursuer:
    """A stand-in GFS whose FIS1 turns exactly to its target at 1 m/s and whose FIS2 never
    pushes: the steering's geometry alone."""

    def fis_outputs(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        size = obs.target_angle.size
        y1 = np.column_stack([np.ones(size), np.abs(obs.target_angle).ravel()])
        return y1, np.zeros((size, 2))


def _way(ctrl: RigidGFS, pose: np.ndarray) -> float:
    """The direction of the object's travel that the commands at rest at a pose ask for
    (the turn's parts cancel in the mean of the square's vertices)."""
    return float(np.arctan2(*ctrl(_obs(pose))[0].mean(axis=0)[::-1]))


@pytest.mark.parametrize("tangent", [False, True])
def test_on_a_curve_the_tangent_aim_heads_along_the_plan_where_the_chord_cuts_inside(
        tangent: bool) -> None:
    """On a curve of radius 5 m, the object on its plan: with ``tangent_aim`` it heads along
    the plan's tangent (to its 0.1 m segments' chord: half their turn of 0.02 rad);
    without, along the chord to the pose 2 m on (of the outer robots' path: 2 * 5 / 6 m of
    the centre's), which points that arc / (2 r) = 0.167 rad inside the curve."""
    poses, paths = _arc_paths(5.0)
    k = 100 + 40  # 4 m into the curve: the tangent's yaw is 0.8 rad
    ctrl = RigidGFS(_Pursuer(), [paths], [SQUARE], lookahead_m=2.0, tangent_aim=tangent)
    inside = _way(ctrl, poses[k]) - poses[k, 2]
    if tangent:
        assert abs(inside) < 0.0101
    else:
        assert inside == pytest.approx(2.0 * 5.0 / 6.0 / (2 * 5.0), abs=0.01)


@pytest.mark.parametrize("x", [5.3, 5.7])
def test_beside_a_straight_plan_the_tangent_aim_turns_back_at_atan_off_over_reach(
        x: float) -> None:
    """0.5 m beside a straight plan of 1 m samples, between two of them (past the nearest
    one or short of it), the object heads back at atan(0.5 / 2): 2 m along the tangent
    from its foot, not from a sample."""
    t = np.arange(0.0, 21.0)
    paths = RobotPaths.of(robot_paths(np.column_stack([t, 0 * t, 0 * t]), SQUARE))
    ctrl = RigidGFS(_Pursuer(), [paths], [SQUARE], lookahead_m=2.0, tangent_aim=True)
    assert _way(ctrl, np.array([x, 0.5, 0.0])) == pytest.approx(-np.arctan(0.5 / 2.0))


def test_on_the_way_in_the_tangent_aim_heads_straight_for_the_goal() -> None:
    """Within the look-ahead of its plan's end and beside it, the object heads straight at
    the goal with or without ``tangent_aim``, not along the plan's tangent."""
    t = np.arange(0.0, 21.0)
    paths = RobotPaths.of(robot_paths(np.column_stack([t, 0 * t, 0 * t]), SQUARE))
    pose = np.array([19.0, 0.5, 0.0])
    ways = [_way(RigidGFS(_Pursuer(), [paths], [SQUARE], lookahead_m=2.0, tangent_aim=flag),
                 pose) for flag in (False, True)]
    assert ways[1] == pytest.approx(ways[0])
    assert ways[1] == pytest.approx(-np.arctan(0.5 / 1.0))


def test_where_the_plan_turns_on_the_spot_the_tangent_aim_takes_the_chord() -> None:
    """A plan that turns the object where it stands has no tangent there: the aim is the
    look-ahead pose's, as without ``tangent_aim``."""
    yaw = np.linspace(0.0, np.pi / 2, 11)
    t = np.arange(1.0, 11.0)
    poses = np.vstack([np.column_stack([0 * yaw, 0 * yaw, yaw]),
                       np.column_stack([0 * t, t, np.full_like(t, np.pi / 2)])])
    paths = RobotPaths.of(robot_paths(poses, SQUARE))
    pose = np.array([0.0, 0.0, 0.3])
    ways = [_way(RigidGFS(_Pursuer(), [paths], [SQUARE], lookahead_m=2.0, tangent_aim=flag),
                 pose) for flag in (False, True)]
    assert ways[1] == ways[0]


def _drive(ctrl: RigidGFS, poses: np.ndarray, paths: RobotPaths) -> float:
    """The farthest any robot gets from its own path while the object, moving as the
    kinematic model moves it (`rigid_body_velocity`), follows the plan to its end."""
    c, yaw, off = poses[0, :2].copy(), poses[0, 2], 0.0
    for k in range(1200):
        arm = robot_paths(np.array([[*c, yaw]]), SQUARE) - c
        v, w = rigid_body_velocity(arm, ctrl(_obs(np.array([*c, yaw]), time_s=0.1 * k)))
        c, yaw = c + 0.1 * v[0], yaw + 0.1 * w[0]
        off = max(off, float(paths.off_path(robot_paths(np.array([[*c, yaw]]), SQUARE)).max()))
        if np.hypot(*(c - poses[-1, :2])) < 0.1:
            return off
    raise AssertionError("the object did not reach its plan's end")


def test_the_tangent_aim_keeps_the_team_on_a_curve_that_the_chord_cuts() -> None:
    """Driven round a 5 m curve with a 2 m look-ahead, no obstacle heeded: the chord's
    robots cut it by over 0.3 m (pure pursuit's lookahead ** 2 / (2 r) is 0.4 m; this
    genome's FIS1 turns by more than the angle), the tangent's stay within 0.2 m of their
    paths, and within half the chord's."""
    poses, paths = _arc_paths(5.0)
    offs = [_drive(RigidGFS(_gfs(), [paths], [SQUARE], lookahead_m=2.0, heed_within_m=0.0,
                            tangent_aim=flag), poses, paths) for flag in (False, True)]
    chord, tangent = offs
    assert chord > 0.3
    assert tangent < min(0.2, chord / 2)


def test_guidance_takes_a_tangent_aim_only_with_rigid_steering() -> None:
    assert Guidance().tangent_aim is False
    assert Guidance(rigid=True, tangent_aim=True).tangent_aim is True
    with pytest.raises(ValueError, match="'tangent_aim' needs 'rigid'"):
        Guidance(tangent_aim=True)


@pytest.mark.parametrize("value", ["yes", 1])
def test_guidance_refuses_a_rigid_that_is_not_true_or_false(value: object) -> None:
    with pytest.raises(ValueError, match="'rigid' must be true or false"):
        Guidance(rigid=value)  # type: ignore[arg-type]


def test_guidance_refuses_a_negative_heed_within() -> None:
    with pytest.raises(ValueError, match="'heed_within_m' must be a finite number >= 0"):
        Guidance(heed_within_m=-1.0)


@pytest.mark.parametrize("tangent", [False, True])
def test_rigid_steering_takes_the_team_through_a_gap_and_turns_it_to_its_goal(
        gap_world, tangent: bool) -> None:  # noqa: ANN001
    """A wall with a gap off the straight line, the target turned a quarter: the rigid
    steering, as a guidance asks for it (aiming on the chord or the tangent), gets every
    robot to its target without a collision, on the plan."""
    world, plan = gap_world([[24, 7], [24, 9], [26, 9], [26, 7]])
    guidance = Guidance(rigid=True, heed_within_m=1.5, tangent_aim=tangent)
    ctrl = RigidGFS.steered(_gfs(), [RobotPaths.of(plan.robot_paths)], [world], guidance)
    assert ctrl.tangent_aim is tangent
    m = episode_metrics(run_episode(world, ctrl, "kinematic"), world)
    assert m.success and m.min_obstacle_distance_m > 1.0, m.reason
