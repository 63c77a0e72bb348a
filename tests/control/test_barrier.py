"""The shared safety filter: the rigid motion nearest the wanted one that keeps every bound."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import minimize

from control.test_rigid import SQUARE, _arc_paths, _gfs, _obs, _Pursuer, _rigid_fit, _turning_paths
from testbed.control.barrier import filter_motion, project
from testbed.control.knowledge import Link
from testbed.control.rigid import RigidGFS
from testbed.control.sensing import Observation
from testbed.control.sharing import PushBroadcast
from testbed.planning.guide import Guidance
from testbed.planning.local import robot_paths
from testbed.sim.physics.kinematic import rigid_body_velocity

BOUNDS = "FIS2 pushes and obstacle bounds"


def _slsqp(y: np.ndarray, g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The nearest point of {g x <= b} to y, as scipy's SLSQP finds it (the reference)."""
    cons = [{"type": "ineq", "fun": lambda x, i=i: b[i] - g[i] @ x,
             "jac": lambda x, i=i: -g[i]} for i in range(len(b))]
    got = minimize(lambda x: ((x - y) ** 2).sum(), np.zeros(len(y)), constraints=cons,
                   jac=lambda x: 2 * (x - y), method="SLSQP",
                   options={"ftol": 1e-12, "maxiter": 500})
    assert got.success, got.message
    return got.x


def test_the_projection_is_scipys_nearest_point_that_keeps_every_bound() -> None:
    """300 random problems of 1-6 bounds (some with no room, some switched off): the
    exact active-set answer is SLSQP's to 1e-5."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(300):
        k = int(rng.integers(1, 7))
        y = rng.normal(size=3) * 2
        g = rng.normal(size=(k, 3))
        b = np.abs(rng.normal(size=k)) * rng.integers(0, 2, size=k)
        on = rng.random(k) < 0.85
        got = project(y[None], g[None], b[None], on[None])[0]
        worst = max(worst, float(np.abs(got - _slsqp(y, g[on], b[on])).max()))
    assert worst < 1e-5


def test_a_point_that_keeps_every_bound_is_its_own_projection_to_the_last_bit() -> None:
    y = np.array([[0.3, -0.2, 0.1]])
    g = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    got = project(y, g, np.array([[0.5, 0.0]]), np.ones((1, 2), dtype=bool))
    np.testing.assert_array_equal(got, y)


def _twist_reference(wanted: np.ndarray, arms: np.ndarray, toward: np.ndarray,
                     room: np.ndarray, rate: float) -> np.ndarray:
    """The filter's answer found the plain way: SLSQP over the motion's translation and
    turn (about the points' mean) minimizing the points' squared velocity change, each
    bound written on its point's velocity."""
    q = arms - arms.mean(axis=0)
    turn = np.stack([-q[:, 1], q[:, 0]], axis=-1)

    def points(x: np.ndarray) -> np.ndarray:
        return x[:2] + x[2] * turn

    cons = [{"type": "ineq", "fun": lambda x, i=i: rate * max(room[i], 0.0)
             - toward[i] @ points(x)[i]} for i in range(len(room)) if np.isfinite(room[i])]
    got = minimize(lambda x: ((points(x) - wanted) ** 2).sum(), np.zeros(3),
                   constraints=cons, method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    return points(got.x)


def test_the_filter_gives_the_nearest_rigid_motion_that_closes_no_faster_than_allowed() -> None:
    """A turning, moving box whose robots have obstacles ahead, beside and none: the
    filtered commands are one rigid motion, close on each obstacle at most rate x room, and
    are the plain SLSQP answer over the motion's three numbers."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        yaw = rng.uniform(-np.pi, np.pi)
        arms = SQUARE @ np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
        v, w = rng.normal(size=2), rng.normal() * 0.5
        wanted = v + w * np.stack([-arms[:, 1], arms[:, 0]], axis=-1)
        angle = rng.uniform(-np.pi, np.pi, size=4)
        toward = np.column_stack([np.cos(angle), np.sin(angle)])
        room = np.where(rng.random(4) < 0.25, np.inf, rng.uniform(-0.1, 0.5, size=4))
        got = filter_motion(wanted, arms, toward, room, 2.0)
        assert _rigid_fit(arms, got)[2] < 1e-9
        closing = (got * toward).sum(axis=-1)
        assert (closing[np.isfinite(room)] <= 2.0 * np.maximum(room, 0)[np.isfinite(room)]
                + 1e-9).all()
        ref = _twist_reference(wanted, arms, toward, room, 2.0)
        np.testing.assert_allclose(got, ref, atol=1e-5)


def test_the_filter_leaves_a_motion_along_a_wall_and_bounds_it_towards_the_wall() -> None:
    """Robots 0 and 3 (x = +1) have a wall on +x with no room: a motion along y passes as
    it is, a motion at +x stops, and one at 45 degrees keeps only its part along y."""
    toward = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    room = np.array([0.0, np.inf, np.inf, 0.0])
    for v, kept in (([0.0, 0.5], [0.0, 0.5]), ([0.5, 0.0], [0.0, 0.0]),
                    ([0.5, 0.5], [0.0, 0.5])):
        got = filter_motion(np.tile(v, (4, 1)), SQUARE, toward, room, 1.0)
        np.testing.assert_allclose(got, np.tile(kept, (4, 1)), atol=1e-12)


def test_far_from_every_obstacle_the_filter_changes_nothing() -> None:
    wanted = np.array([0.4, 0.1]) + 0.3 * np.stack([-SQUARE[:, 1], SQUARE[:, 0]], axis=-1)
    toward = np.tile([1.0, 0.0], (4, 1))
    got = filter_motion(wanted, SQUARE, toward, np.full(4, 5.0), 1.0)
    np.testing.assert_allclose(got, wanted, atol=1e-12)


def _barrier_drive(rate: float, rock_m: float, threshold: float = 1.0) -> tuple[float, bool]:
    """Round a 5 m curve with a 2 m look-ahead on the chord (which cuts inside by about
    0.4 m), a round rock of radius ``rock_m`` at the curve's centre, no FIS2: the nearest
    any robot comes to the rock, and whether the object reached its plan's end."""
    poses, paths = _arc_paths(5.0)
    centre = np.array([10.0, 5.0])
    cast = PushBroadcast([Link()], ["a"], 4, BOUNDS if rate > 0 else "FIS2 pushes")
    ctrl = RigidGFS(_Pursuer(), [paths], [SQUARE], lookahead_m=2.0, heed_within_m=0.0,
                    broadcast=cast, barrier_rate=rate, thresholds=[threshold])
    c, yaw, nearest = poses[0, :2].copy(), poses[0, 2], np.inf
    for k in range(1500):
        pos = robot_paths(np.array([[*c, yaw]]), SQUARE)[0]
        gap = centre - pos
        d = np.hypot(gap[:, 0], gap[:, 1]) - rock_m
        nearest = min(nearest, float(d.min()))
        base = _obs(np.array([*c, yaw]), time_s=0.1 * k)
        obs = Observation(**{**base.__dict__, "obstacle": (pos + gap / (d + rock_m)[:, None]
                                                           * rock_m)[None],
                             "obstacle_distance": d[None]})
        v, w = rigid_body_velocity(pos - c, ctrl(obs))
        c, yaw = c + 0.1 * v[0], yaw + 0.1 * w[0]
        if np.hypot(*(c - poses[-1, :2])) < 0.1:
            return nearest, True
    return nearest, False


def test_the_barrier_keeps_a_robot_off_a_rock_that_the_chord_cuts_into() -> None:
    """The inner robots' paths keep 1.15 m from the rock: without the barrier the chord
    takes them within the 1 m threshold; with it they keep the threshold and the margin to
    within a centimetre, and the object still reaches its plan's end."""
    rock = float(np.hypot(4.0, 1.0)) - 1.15  # the inner corners ride at sqrt(4^2 + 1^2)
    without, done = _barrier_drive(0.0, rock)
    assert done and without < 1.0
    kept, done = _barrier_drive(1.0, rock)
    assert done and kept > 1.04


def test_another_robots_bound_reaches_a_robots_command_only_by_its_message() -> None:
    """Robot 1 senses an obstacle dead ahead with no room at step 0: robot 0's command at
    step 0 is as without it; at step 1 (the message delivered) the team stops closing on it,
    robot 0 too."""
    _, paths = _turning_paths()
    obs = _obs(np.array([4.0, 0.0, 0.0]))
    ahead = obs.position.copy()
    ahead[0, 1, 0] += 1.02
    near = Observation(**{**obs.__dict__, "obstacle": ahead,
                          "obstacle_distance": np.array([[50, 1.02, 50, 50]])})

    def run(first: Observation) -> tuple:
        ctrl = RigidGFS(_gfs(), [paths], [SQUARE], broadcast=PushBroadcast([Link()], ["a"],
                                                                            4, BOUNDS),
                        barrier_rate=1.0, thresholds=[1.0])
        a = ctrl(first)
        return a, ctrl(Observation(**{**first.__dict__, "time_s": np.full(1, 0.1)}))

    (a0, a1), (b0, b1) = run(obs), run(near)
    np.testing.assert_array_equal(a0[0, 0], b0[0, 0])
    assert a1[0, 0, 0] > 0.1 and abs(b1[0, 0, 0]) < 1e-9  # it drove at +x; now it cannot


def test_each_robot_sends_its_push_its_obstacles_bearing_and_its_room() -> None:
    """Robot 1's obstacle 1.3 m off along -y, the threshold 0.8 m, the margin 0.1 m: its
    message carries the bearing (0, -1) and the room 0.4 m; robots that sense nothing send
    no bearing."""
    _, paths = _turning_paths()
    obs = _obs(np.array([4.0, 0.0, 0.0]))
    seen = obs.position.copy()
    seen[0, 1, 1] -= 1.3
    near = Observation(**{**obs.__dict__, "obstacle": seen,
                          "obstacle_distance": np.array([[50, 1.3, 50, 50]])})
    cast = PushBroadcast([Link()], ["a"], 4, BOUNDS)
    ctrl = RigidGFS(_gfs(), [paths], [SQUARE], broadcast=cast, barrier_rate=1.0,
                    barrier_margin_m=0.1, thresholds=[0.8], heed_within_m=0.0)
    ctrl(near)
    ctrl(Observation(**{**near.__dict__, "time_s": np.full(1, 0.1)}))
    np.testing.assert_allclose(cast.latest[0, 1], [0.0, 0.0, 0.0, -1.0, 0.4], atol=1e-12)
    np.testing.assert_array_equal(cast.latest[0, [0, 2, 3], 2:4], 0.0)
    assert cast.record(0)["carries"] == BOUNDS


def test_far_from_every_obstacle_the_team_drives_as_without_the_barrier() -> None:
    """Turning on its plan with every obstacle 50 m off: the barrier's commands are those of
    shared pushes alone, turn included, to 1e-12."""
    _, paths = _turning_paths()
    got = []
    for rate, carries in ((0.0, "FIS2 pushes"), (1.0, BOUNDS)):
        ctrl = RigidGFS(_gfs(), [paths], [SQUARE], broadcast=PushBroadcast(
            [Link()], ["a"], 4, carries), barrier_rate=rate, thresholds=[1.0])
        obs = _obs(np.array([14.0, 0.3, 0.5]))
        ahead = obs.position + np.array([50.0, 0.0])
        obs = Observation(**{**obs.__dict__, "obstacle": ahead})
        got.append([ctrl(Observation(**{**obs.__dict__, "time_s": np.full(1, t)}))
                    for t in (0.0, 0.1)])
    assert abs(_rigid_fit(_obs(np.array([14.0, 0.3, 0.5])).position[0], got[0][1][0])[1]) > 0.05
    np.testing.assert_allclose(got[1], got[0], atol=1e-12)


def test_steered_takes_each_worlds_threshold_and_sends_the_bounds() -> None:
    world = SimpleNamespace(layout=SimpleNamespace(offsets=SQUARE), scenario=SimpleNamespace(
        name="a", simulation=SimpleNamespace(control_dt_s=0.1),
        limits=SimpleNamespace(collision_threshold_m=0.7)))
    guidance = Guidance(rigid=True, share_avoidance=True, barrier_rate=2.0,
                        barrier_margin_m=0.02)
    ctrl = RigidGFS.steered(_gfs(), [_turning_paths()[1]], [world], guidance)
    assert list(ctrl.thresholds) == [0.7] and ctrl.barrier_rate == 2.0
    assert ctrl.barrier_margin_m == 0.02 and ctrl.broadcast.carries == BOUNDS


def test_guidance_takes_a_barrier_only_with_shared_avoidance() -> None:
    assert Guidance().barrier_rate == 0.0
    assert Guidance(rigid=True, share_avoidance=True, barrier_rate=1.0).barrier_rate == 1.0
    with pytest.raises(ValueError, match="'barrier_rate' needs 'share_avoidance'"):
        Guidance(rigid=True, barrier_rate=1.0)
    with pytest.raises(ValueError, match="'barrier_margin_m' must be a finite number >= 0"):
        Guidance(barrier_margin_m=-0.1)
    with pytest.raises(ValueError, match="a barrier needs a broadcast"):
        RigidGFS(_gfs(), [_turning_paths()[1]], [SQUARE], barrier_rate=1.0, thresholds=[1.0])
