"""Plan following: each robot tracks its own path of the plan on the shared clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.planning.lattice import LatticePlanner
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


def test_timing_keeps_the_fastest_robot_at_the_speed() -> None:
    from testbed.planning.lattice import Plan

    pts = np.zeros((3, 2, 2))
    pts[1] = [[1.0, 0.0], [0.5, 0.0]]  # robot 1 moves 1 m, robot 2 0.5 m
    pts[2] = [[1.0, 2.0], [0.5, 1.0]]
    plan = Plan(np.zeros((2, 3)), pts, 0.0, 0.0, 1.0, 2.0)
    timed = TimedPath.of(plan, 0.5)
    np.testing.assert_allclose(timed.t, [0.0, 2.0, 6.0])
    ref, vel = timed.at(1.0)
    np.testing.assert_allclose(ref, [[0.5, 0.0], [0.25, 0.0]])
    np.testing.assert_allclose(vel, [[0.5, 0.0], [0.25, 0.0]])
    ref, vel = timed.at(99.0)
    np.testing.assert_allclose(ref, pts[-1])
    assert not vel.any()


@pytest.mark.parametrize("physics", ["kinematic", "mujoco"])
def test_the_team_follows_a_plan_through_a_gap(write_scenario, flat_doc, tmp_path,  # noqa: ANN001
                                               physics: str) -> None:
    """A wall with a gap between (5, 15) and (25, 15), and a 90 deg turn: tracking
    the plan arrives without coming within the collision threshold."""
    trav = np.zeros((61, 61))
    trav[:, 29:32] = 3.0  # a 3 m wall ...
    trav[21:40, 29:32] = 0.0  # ... with a gap (narrower after the slope analysis)
    np.save(tmp_path / "wall.npy", trav)
    flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 16], [6, 16], [6, 14], [4, 14]],
                        "target": [[24, 14], [24, 16], [26, 16], [26, 14]]}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    plan = LatticePlanner(world.tmap, world.layout.offsets, 1.0, spacing_m=1.0,
                          headings=16).plan(world.layout.start, world.layout.goal)
    assert plan is not None
    assert math.isclose(abs(world.layout.goal.yaw - world.layout.start.yaw), math.pi / 2)
    m = episode_metrics(run_episode(world, PlanFollower([TimedPath.of(plan, 1.0)]), physics),
                        world)
    assert m.success, m.reason
    assert m.min_obstacle_distance_m > 1.0
    assert m.path_length_total_m < 1.1 * plan.length_m
