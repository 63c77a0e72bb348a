"""The object's static tilt: the plane through the terrain under its robots, checked on tilted
planes at several yaws; the planner keeps below the limit less its margin where it can."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.planning.lattice import LatticePlanner
from testbed.planning.tilt import max_tilt, robot_tilt, static_tilt
from testbed.sim.layout import Pose2D
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import TraversabilityMap

SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])
LOPSIDED = np.array([[-1.5, 1.0], [1.7, 0.8], [1.2, -1.1], [-1.0, -0.6], [0.2, 0.1]])


def _plane(sx: float, sy: float, n: int = 81) -> ElevationMap:
    """A 40 m map z = sx * x + sy * y (bilinear heights are exact on it)."""
    xy = np.arange(n) * 0.5
    return ElevationMap(sx * xy[None, :] + sy * xy[:, None], 0.5, 0.5)


@pytest.mark.parametrize("offsets", [SQUARE, LOPSIDED])
def test_a_slope_along_x_is_pitch_at_yaw_0_roll_at_yaw_90_and_both_at_45(offsets) -> None:
    s = math.tan(math.radians(4.0))
    elevation = _plane(s, 0.0)
    poses = np.array([[20.0, 20.0, 0.0], [20.0, 20.0, math.pi / 4], [20.0, 20.0, math.pi / 2],
                      [20.0, 20.0, math.pi]])
    roll, pitch = static_tilt(elevation, poses, offsets)
    diag = math.degrees(math.atan(s * math.sqrt(0.5)))
    # front (+u) up is a positive pitch, left (+v) up a positive roll
    np.testing.assert_allclose(pitch, [4.0, diag, 0.0, -4.0], atol=1e-9)
    np.testing.assert_allclose(roll, [0.0, -diag, -4.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(max_tilt(elevation, poses, offsets), [4.0, diag, 4.0, 4.0],
                               atol=1e-9)


def test_any_plane_at_any_yaw_and_many_poses_at_once() -> None:
    sx, sy = 0.05, -0.03
    elevation = _plane(sx, sy)
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(5, 35, (7, 3, 2)).reshape(-1, 2),
                             rng.uniform(-4, 4, 21)]).reshape(7, 3, 3)
    roll, pitch = static_tilt(elevation, poses, LOPSIDED)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    np.testing.assert_allclose(pitch, np.degrees(np.arctan(sx * c + sy * s)), atol=1e-9)
    np.testing.assert_allclose(roll, np.degrees(np.arctan(-sx * s + sy * c)), atol=1e-9)
    assert roll.shape == (7, 3)


def test_robots_on_one_line_have_no_plane() -> None:
    with pytest.raises(ValueError, match="not on one line"):
        robot_tilt(_plane(0.1, 0.0), np.zeros((2, 3, 2)), np.array([[0, 0], [1, 1], [2, 2.0]]))
    with pytest.raises(ValueError, match="at least 3"):
        robot_tilt(_plane(0.1, 0.0), np.zeros((2, 2, 2)), np.array([[0, 0], [1, 1.0]]))


def _hill(slope_deg: float, radius: float = 6.0) -> ElevationMap:
    """A flat 40 x 30 m map with a smooth round hill at (20, 15) m whose steepest slope is
    ``slope_deg`` (z = h cos^2(pi r / 2R) inside radius R)."""
    ys, xs = np.mgrid[0:61, 0:81] * 0.5
    r = np.hypot(xs - 20.0, ys - 15.0)
    h = math.tan(math.radians(slope_deg)) * 2 * radius / math.pi
    z = np.where(r < radius, h * np.cos(np.pi * r / (2 * radius)) ** 2, 0.0)
    return ElevationMap(z, 0.5, 0.5)


def _open(elevation: ElevationMap) -> TraversabilityMap:
    shape = elevation.shape
    return TraversabilityMap(np.zeros(shape), np.ones(shape, dtype=bool), 0.5, 0.5, 3.0, 2)


def test_a_tilt_aware_plan_goes_round_a_hill_that_the_shortest_crosses() -> None:
    elevation = _hill(5.0)
    start, goal = Pose2D(4.0, 15.0, 0.0), Pose2D(36.0, 15.0, 0.0)
    blind = LatticePlanner(_open(elevation), SQUARE, 1.0, headings=16,
                           elevation=elevation).plan(start, goal)
    aware = LatticePlanner(_open(elevation), SQUARE, 1.0, headings=16, elevation=elevation,
                           tilt_limit_deg=3.0, tilt_margin_deg=0.5).plan(start, goal)
    assert blind.length_m == pytest.approx(4 * 32.0) and blind.max_tilt_deg > 3.0
    assert math.isnan(blind.tilt_limit_deg) and aware.tilt_limit_deg == 3.0
    assert aware.max_tilt_deg < 2.5
    assert 4 * 32.0 < aware.length_m < 1.25 * 4 * 32.0  # round the hill, not far
    # off the hill's top row, not through it
    centre = aware.robot_paths.mean(axis=1)
    assert np.abs(centre[np.abs(centre[:, 0] - 20.0) < 1.0, 1] - 15.0).min() > 4.0
    again = LatticePlanner(_open(elevation), SQUARE, 1.0, headings=16, elevation=elevation,
                           tilt_limit_deg=3.0).plan(start, goal)
    np.testing.assert_array_equal(again.poses, aware.poses)  # deterministic


def test_where_every_way_is_tilted_a_plan_is_still_found() -> None:
    """The whole map slopes by 5 deg: every pose is beyond the limit, and the plan is found
    (turned towards 45 deg, where the slope is shared between roll and pitch)."""
    elevation = _plane(math.tan(math.radians(5.0)), 0.0, n=61)
    start, goal = Pose2D(5.0, 15.0, 0.0), Pose2D(25.0, 15.0, 0.0)
    plan = LatticePlanner(_open(elevation), SQUARE, 1.0, headings=16, elevation=elevation,
                          tilt_limit_deg=3.0).plan(start, goal)
    assert plan is not None and plan.max_tilt_deg == pytest.approx(5.0, abs=1e-9)
    np.testing.assert_allclose(plan.robot_paths[-1], goal.apply(SQUARE), atol=1e-12)


def test_a_rock_under_one_corner_tilts_the_object_as_it_rests_on_three_robots() -> None:
    """A 2 m square with one corner on a 0.1 m rock: the support triangles through that corner
    rise by 0.1 m over 2 m along each axis (atan(0.05) = 2.86 deg), where the least-squares
    plane through all four says half that."""
    from testbed.planning.tilt import plane_fit, support_fits

    offsets = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    z = np.zeros((20, 20))
    z[15, 15] = 0.1  # a rock at (7.5, 7.5) on a 0.5 m grid
    em = ElevationMap(z, 0.5, 0.5)
    roll, pitch = robot_tilt(em, np.array([[[7.5, 7.5], [5.5, 7.5], [5.5, 5.5], [7.5, 5.5]]]),
                             offsets)
    assert max(abs(roll[0]), abs(pitch[0])) == pytest.approx(math.degrees(math.atan(0.05)),
                                                             abs=1e-9)
    ls = plane_fit(offsets)[1:] @ np.array([0.1, 0.0, 0.0, 0.0])
    assert np.degrees(np.arctan(np.abs(ls))).max() == pytest.approx(
        math.degrees(math.atan(0.025)), abs=1e-9)
    assert support_fits(offsets).shape == (5, 2, 4)  # the plane and four triangles
    flat = robot_tilt(em, np.array([[[2.5, 2.5], [0.5, 2.5], [0.5, 0.5], [2.5, 0.5]]]), offsets)
    assert flat[0][0] == 0.0 and flat[1][0] == 0.0
