"""Valid but unusual inputs: mixed training scenarios, small teams, NoData edges, coarse cells."""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from testbed.control.genome import initial_population
from testbed.control.gfs import GFSController
from testbed.episodes.runner import run_episode
from testbed.errors import ScenarioError
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import check_scenario_map
from testbed.sim.physics.kinematic import KinematicBackend
from testbed.sim.world import build_world
from testbed.training.fitness import TrainingObjective, scenario_paths

from _support import FixedCommands


def _three_robots(doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    doc["name"] = "three"
    doc["team"] = {"initial": doc["team"]["initial"][:3], "target": doc["team"]["target"][:3]}
    return doc


def _fast(doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    doc["name"] = "fast"
    doc["simulation"] = {"control_dt_s": 0.05, "timestep_s": 0.005}
    return doc


@pytest.mark.parametrize("physics", ["kinematic", "mujoco"])
def test_training_mixes_team_sizes_and_control_periods(write_scenario, flat_doc,
                                                       physics: str) -> None:
    """Each scenario is trained on as its file says, as if it were evaluated alone."""
    flat_doc["limits"]["max_time_s"] = 8
    paths = [write_scenario(d) for d in (flat_doc, _three_robots(flat_doc), _fast(flat_doc))]
    objective = TrainingObjective(scenario_paths(paths), physics=physics)
    genomes = initial_population(2, seed=3)
    worlds, results = objective.episodes(genomes)
    assert [w.scenario.name for w in worlds] == ["flat", "three", "fast"] * 2
    for i, (world, result) in enumerate(zip(worlds, results, strict=True)):
        alone = run_episode(world, GFSController(genomes[i // 3]), physics,
                            stall=objective.stall, energy=False)
        np.testing.assert_array_equal(result.robot_pos, alone.robot_pos)
        assert result.reason == alone.reason
        dt = np.diff(result.t)
        assert dt.size and np.allclose(dt, world.scenario.simulation.control_dt_s)
    assert len(objective(genomes)) == 2


def test_kinematic_batch_rejects_mixed_control_periods(write_scenario, flat_doc) -> None:
    worlds = [build_world(load_scenario(write_scenario(d))) for d in (flat_doc, _fast(flat_doc))]
    with pytest.raises(ValueError, match="control_dt_s"):
        KinematicBackend(worlds)


def test_two_robots_cannot_hold_the_object_level(write_scenario, flat_doc) -> None:
    flat_doc["team"] = {"initial": [[4, 6], [6, 6]], "target": [[21, 21], [21, 19]]}
    with pytest.raises(ScenarioError, match="at least 3"):
        load_scenario(write_scenario(flat_doc))


def test_start_or_target_within_the_collision_threshold(write_scenario, flat_doc) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [23.0, 23.0], "radius": 0.5, "height_m": 1.0}]
    with pytest.raises(ScenarioError, match=r"\[team\].target: robot 1 .* collision threshold"):
        build_world(load_scenario(write_scenario(flat_doc)))


def test_kinematic_ground_next_to_nodata_is_defined(write_scenario, flat_doc,
                                                    tmp_path: Path) -> None:
    """The half cell between the last valid cell and NoData has a height (MuJoCo's heightfield
    fills NoData the same way), so a team there is not a physics failure."""
    z = np.zeros((61, 61))
    z[:, 50:] = np.nan  # NoData from x = 25 m
    np.save(tmp_path / "z.npy", z)
    flat_doc["terrain"] = {"source": "file", "path": "z.npy", "resolution_m": 0.5}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    edge = np.array([[24.7, 10.0]])
    assert np.isnan(world.elevation.height_at(edge)).all()
    assert world.ground.height_at(edge)[0] == 0.0
    backend = KinematicBackend([world])
    backend.reset()
    backend._centre[0] = (23.4, 10.0)  # the east robots in the half cell next to NoData
    state = backend._state()
    assert not state.failed[0] and np.isfinite(state.robot_pos).all()


def test_standing_on_an_obstacle_cell_is_a_collision(write_scenario, flat_doc) -> None:
    """With a zero threshold a robot collides when it drives onto a non-traversable cell (cells
    wider than the threshold once let it cross between their centres): the robot on the cell
    is at distance 0 from it, and only such a robot."""
    flat_doc["limits"]["collision_threshold_m"] = 0.0
    flat_doc["terrain"]["features"] = [
        {"shape": "rect", "center": [15.0, 5.0], "size": [1.0, 8.0], "height_m": 2.0}]
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.tile([1.0, 0.0], (4, 1))), "kinematic")
    assert result.reason == "collision"
    xy = result.robot_pos[-1, :, :2]
    cells = np.rint(xy / [world.tmap.dx, world.tmap.dy]).astype(int)
    on = world.tmap.obstacles[cells[:, 1], cells[:, 0]]
    assert on.any()
    np.testing.assert_array_equal(result.obstacle_distance[-1] == 0.0, on)
    assert (result.obstacle_distance[:-1] > 0.0).all()


def test_no_shortest_path_on_cells_too_coarse(write_scenario, flat_doc) -> None:
    flat_doc["terrain"].update(size_m=400.0, resolution_m=40.0)  # cells of 40 m, paths of 240
    flat_doc["team"] = {"initial": [[40, 60], [60, 60], [60, 40], [40, 40]],
                        "target": [[210, 210], [210, 190], [190, 190], [190, 210]]}
    flat_doc["object"] = {"size_m": [20.0, 20.0, 0.3]}
    flat_doc["limits"]["max_time_s"] = 600
    assert math.isnan(check_scenario_map(build_world(load_scenario(
        write_scenario(flat_doc)))).shortest_ratio)


def test_start_at_the_target_has_no_ratio_and_no_warning(write_scenario, flat_doc) -> None:
    flat_doc["team"]["target"] = flat_doc["team"]["initial"]
    world = build_world(load_scenario(write_scenario(flat_doc)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isnan(check_scenario_map(world).shortest_ratio)
