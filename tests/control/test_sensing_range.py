"""A sensing range: beyond it a robot sees no obstacle, and the true distance is kept."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from testbed._repo import models_dir
from testbed.control.files import load_controller
from testbed.control.sensing import Sensor
from testbed.sim.physics.base import TeamState
from testbed.sim.world import load_world
from testbed.terrain.traversability import TraversabilityMap

CELL_M = 0.5


def _world(range_m: float | None) -> SimpleNamespace:
    """A 60 m map with one obstacle cell centred at (30, 30), and a sensing range (None:
    a world that has none to say, as a World without [sensing])."""
    trav = np.ones((121, 121), dtype=bool)
    trav[60, 60] = False
    tmap = TraversabilityMap(np.zeros(trav.shape), trav, CELL_M, CELL_M, 3.0, 2)
    return (SimpleNamespace(tmap=tmap) if range_m is None
            else SimpleNamespace(tmap=tmap, sensing_range_m=range_m))


def _state(pos: np.ndarray) -> TeamState:
    b, n = pos.shape[:2]
    xyz = np.concatenate([pos, np.zeros((b, n, 1))], axis=-1)
    return TeamState(robot_pos=xyz, robot_vel=np.zeros((b, n, 2)), box_pos=xyz.mean(axis=1),
                     box_quat=np.tile([1.0, 0, 0, 0], (b, 1)), failed=np.zeros(b, bool),
                     energy_j=np.zeros(b))


# robots 12 m and 8 m east of the obstacle cell's near side (its centre is 0.25 m farther)
POS = np.array([[[42.25, 30.0], [38.25, 30.0]]])
TARGETS = np.array([[[50.0, 50.0], [50.0, 10.0]]])


def test_beyond_the_range_no_obstacle_is_seen() -> None:
    obs = Sensor([_world(10.0)]).observe(_state(POS), TARGETS)
    assert obs.obstacle_distance[0, 0] == np.inf
    np.testing.assert_array_equal(obs.obstacle[0, 0], POS[0, 0])  # its own position
    assert obs.obstacle_angle[0, 0] == 0.0 and obs.cell_distance[0, 0] == np.inf
    assert obs.obstacle_distance[0, 1] == pytest.approx(8.0)
    np.testing.assert_allclose(obs.obstacle[0, 1], [30.25, 30.0])
    assert obs.cell_distance[0, 1] == pytest.approx(8.0)
    np.testing.assert_allclose(obs.true_distance[0], [12.0, 8.0])  # the collision rule's


def test_the_map_edge_is_sensed_within_range_too() -> None:
    pos = np.array([[[52.0, 30.0], [30.0, 4.0]]])  # 8 m and 4 m from the map's edge
    obs = Sensor([_world(10.0)]).observe(_state(pos), TARGETS)
    np.testing.assert_allclose(obs.obstacle_distance[0], [8.0, 4.0])
    np.testing.assert_allclose(obs.obstacle[0], [[60.0, 30.0], [30.0, 0.0]])


@pytest.mark.parametrize("range_m", [None, np.inf])
def test_without_a_range_the_observation_is_todays(range_m: float | None) -> None:
    sensor = Sensor([_world(range_m)])
    obs = sensor.observe(_state(POS), TARGETS)
    pos, dist, cells = sensor.clearance.sense(POS)
    assert obs.true_distance is obs.obstacle_distance
    np.testing.assert_array_equal(obs.obstacle_distance, dist)
    np.testing.assert_array_equal(obs.obstacle, pos)
    np.testing.assert_array_equal(obs.cell_distance, cells)
    far = Sensor([_world(1e9)]).observe(_state(POS), TARGETS)
    for name in ("obstacle", "obstacle_distance", "obstacle_angle", "cell_distance"):
        np.testing.assert_array_equal(getattr(far, name), getattr(obs, name))


def test_each_episode_has_its_own_range_and_subsets_keep_the_true_distance() -> None:
    sensor = Sensor([_world(10.0), _world(None), _world(5.0)])
    pos = np.repeat(POS, 3, axis=0)
    obs = sensor.observe(_state(pos), np.repeat(TARGETS, 3, axis=0))
    np.testing.assert_allclose(obs.obstacle_distance,
                               [[np.inf, 8.0], [12.0, 8.0], [np.inf, np.inf]])
    np.testing.assert_allclose(obs.true_distance, [[12.0, 8.0]] * 3)
    part = obs.subset(np.array([2]))
    np.testing.assert_allclose(part.true_distance, [[12.0, 8.0]])
    rows = sensor.observe(_state(pos), np.repeat(TARGETS, 3, axis=0), rows=np.array([0, 2]))
    np.testing.assert_allclose(rows.obstacle_distance, [[np.inf, 8.0], [np.inf, np.inf]])


@pytest.mark.parametrize("name", ["controller.json", "apf"])
def test_controllers_see_no_obstacle_beyond_the_range(name: str) -> None:
    """With no obstacle in range the commands are finite, and the GFS's FIS2 reads d_o at its
    far end: the same command as for an obstacle at that distance straight ahead."""
    arg = "apf" if name == "apf" else models_dir() / name
    if name != "apf" and not arg.exists():
        pytest.skip("no trained controller shipped")
    controller, _ = load_controller(arg)
    sensor = Sensor([_world(10.0)])
    obs = sensor.observe(_state(POS), TARGETS)
    cmd = controller(obs)
    assert cmd.shape == (1, 2, 2) and np.all(np.isfinite(cmd))
    if name == "apf":
        return
    hi = controller._structures[1].inputs[0].hi
    _, y2 = controller.fis_outputs(obs)
    far = replace(obs, obstacle_distance=np.full((1, 2), float(hi)))
    _, y2_far = controller.fis_outputs(far)
    np.testing.assert_array_equal(y2[0], y2_far[0])


def test_a_scenario_range_reaches_the_sensor(write_scenario, flat_doc) -> None:
    flat_doc["sensing"] = {"range_m": 3.0}
    world = load_world(write_scenario(flat_doc))
    assert world.sensing_range_m == 3.0
    sensor = Sensor([world])
    pos = np.array([[[15.0, 15.0], [15.0, 2.0]]])  # 15 m and 2 m from the map's edge
    obs = sensor.observe(_state(pos), TARGETS)
    np.testing.assert_allclose(obs.obstacle_distance[0], [np.inf, 2.0])
    np.testing.assert_allclose(obs.true_distance[0], [15.0, 2.0])
