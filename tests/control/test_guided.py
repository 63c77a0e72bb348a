"""The planner-guided GFS: look-ahead targets on each robot's own path, decentralized."""

from __future__ import annotations

import numpy as np

from testbed.control.files import load_controller
from testbed.control.guided import GuidedGFS, RobotPaths
from testbed.control.sensing import Observation
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.lattice import LatticePlanner
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


def _line_paths(n: int = 2) -> RobotPaths:
    """Robot i drives along y = 10 i from x = 0 to x = 20, sampled every 0.5 m."""
    x = np.arange(41) * 0.5
    pts = np.stack([np.stack([x, np.full_like(x, 10.0 * i)], axis=-1) for i in range(n)],
                   axis=1)
    return RobotPaths.of(pts)


def _obs(pos: np.ndarray) -> Observation:
    n = pos.shape[0]
    z = np.zeros((1, n))
    return Observation(position=pos[None], velocity=np.zeros((1, n, 2)), heading=z,
                       target=pos[None], target_distance=z, target_angle=z,
                       obstacle=pos[None], obstacle_distance=np.full((1, n), 50.0),
                       obstacle_angle=z, cell_distance=np.full((1, n), 50.0),
                       episode=np.zeros(1, dtype=int), time_s=np.zeros(1))


def test_targets_lead_by_the_look_ahead_and_end_at_the_path_end() -> None:
    ctrl = GuidedGFS(load_controller(None)[0], [_line_paths()], lookahead_m=4.0)
    tgt = ctrl.targets(_obs(np.array([[3.1, 0.4], [1.0, 10.0]])))
    np.testing.assert_allclose(tgt[0], [[7.0, 0.0], [5.0, 10.0]])
    tgt = ctrl.targets(_obs(np.array([[18.0, 0.0], [19.0, 10.0]])))
    np.testing.assert_allclose(tgt[0], [[20.0, 0.0], [20.0, 10.0]])  # the real targets


def test_progress_never_goes_back_and_a_lost_robot_finds_its_place() -> None:
    ctrl = GuidedGFS(load_controller(None)[0], [_line_paths(1)], lookahead_m=2.0)
    ctrl.targets(_obs(np.array([[10.0, 0.0]])))
    # a step back, still near its place: progress holds
    assert ctrl.targets(_obs(np.array([[8.5, 0.5]])))[0, 0, 0] == 12.0
    # pushed 5 m off its path: it relocates on the whole path
    assert ctrl.targets(_obs(np.array([[4.0, 5.0]])))[0, 0, 0] == 6.0


def test_each_robot_uses_only_its_own_path_and_position() -> None:
    paths = _line_paths()
    ctrl_a = GuidedGFS(load_controller(None)[0], [paths])
    moved = paths.points.copy()
    moved[:, 1, 1] += 3.0  # robot 2's path elsewhere
    ctrl_b = GuidedGFS(load_controller(None)[0], [RobotPaths.of(moved)])
    pos = np.array([[2.0, 0.0], [2.0, 11.0]])
    a, b = ctrl_a(_obs(pos)), ctrl_b(_obs(pos))
    np.testing.assert_array_equal(a[0, 0], b[0, 0])
    assert not np.array_equal(a[0, 1], b[0, 1])


def test_guidance_takes_the_team_through_a_gap(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """A wall between start and target with a gap off the straight line: guided along a plan
    that keeps the clearance the GFS was trained for (threshold + 0.5 m), the shipped GFS
    gets through without a collision."""
    trav = np.zeros((61, 61))
    trav[:, 29:32] = 3.0
    trav[40:58, 29:32] = 0.0  # a gap at y = 20..29 m
    np.save(tmp_path / "wall.npy", trav)
    flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 9], [6, 9], [6, 7], [4, 7]],
                        "target": [[24, 9], [26, 9], [26, 7], [24, 7]]}
    flat_doc["limits"]["max_time_s"] = 120
    world = build_world(load_scenario(write_scenario(flat_doc)))
    plan = LatticePlanner(world.tmap, world.layout.offsets, 1.5, spacing_m=1.0,
                          headings=16).plan(world.layout.start, world.layout.goal)
    assert plan is not None
    guided = GuidedGFS(load_controller(None)[0], [RobotPaths.of(plan.robot_paths)])
    m = episode_metrics(run_episode(world, guided, "kinematic"), world)
    assert m.success and m.min_obstacle_distance_m > 1.0, m.reason
