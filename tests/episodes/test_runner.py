"""Episodes: termination, metrics, determinism, and MuJoCo against the kinematic model."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from testbed.control.apf import APFController
from testbed.control.genome import initial_population
from testbed.control.gfs import GFSController
from testbed.control.sensing import relative_angle
from testbed.episodes.metrics import episode_metrics, path_lengths
from testbed.episodes.result import StallRule
from testbed.episodes.runner import run_episode, run_episodes
from testbed.scenario.load import load_scenario
from testbed.sim.physics import mujoco as mj_backend
from testbed.sim.physics.kinematic import rigid_body_velocity
from testbed.sim.world import build_world

from _support import FixedCommands

REQUIRED_METRICS = {"success", "collided", "reason", "time_s", "path_length_m",
                    "path_length_total_m", "straight_line_total_m", "final_error_m",
                    "min_obstacle_distance_m", "max_abs_roll_deg", "max_abs_pitch_deg",
                    "energy_j"}


@pytest.fixture
def flat_world(write_scenario, flat_doc):
    return build_world(load_scenario(write_scenario(flat_doc)))


@pytest.mark.parametrize("physics", ["mujoco", "kinematic"])
def test_apf_reaches_target_on_flat(flat_world, physics: str) -> None:
    result = run_episode(flat_world, APFController(), physics)
    m = episode_metrics(result, flat_world)
    assert REQUIRED_METRICS <= set(m.to_dict())
    assert m.success and not m.collided and m.reason == "success"
    assert max(m.final_error_m) <= 0.2
    straight = float(np.linalg.norm(flat_world.scenario.team.target
                                    - flat_world.scenario.team.initial, axis=1).sum())
    assert m.straight_line_total_m == pytest.approx(straight)
    assert m.path_length_total_m == pytest.approx(sum(m.path_length_m))
    assert m.path_length_total_m >= straight - 4 * 0.2
    json.dumps(m.to_dict())  # JSON-ready
    if physics == "mujoco":
        assert m.energy_j > 0
    else:
        assert m.energy_j is None


def test_backends_agree_on_flat_ground(flat_world) -> None:
    """Same controller, flat ground: MuJoCo tracks the kinematic model within 5 cm."""
    a = run_episode(flat_world, APFController(), "mujoco")
    b = run_episode(flat_world, APFController(), "kinematic")
    n = min(len(a.t), len(b.t))
    gap = np.linalg.norm(a.robot_pos[:n, :, :2] - b.robot_pos[:n, :, :2], axis=-1)
    assert gap.max() < 0.05, gap.max()
    assert abs(a.time_s - b.time_s) <= 1.0


def test_same_inputs_same_result(flat_world) -> None:
    """Bitwise repeatable; the second run reuses the first one's MjData (reset)."""
    a = run_episode(flat_world, APFController(), "mujoco")
    spare = mj_backend._SPARE.get(flat_world)
    assert spare and len(spare) == 1
    b = run_episode(flat_world, APFController(), "mujoco")
    np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
    np.testing.assert_array_equal(a.box_quat, b.box_quat)
    np.testing.assert_array_equal(a.energy_j, b.energy_j)


def test_energy_can_be_skipped(flat_world) -> None:
    with_energy = run_episode(flat_world, APFController(), "mujoco")
    without = run_episode(flat_world, APFController(), "mujoco", energy=False)
    assert np.isnan(without.energy_j).all() and with_energy.energy_j[-1] > 0
    np.testing.assert_array_equal(with_energy.robot_pos, without.robot_pos)


def test_batch_equals_single(write_scenario, flat_doc, flat_world) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [12.0, 12.0], "radius": 1.5, "height_m": 1.5}]
    other = build_world(load_scenario(write_scenario(flat_doc)))
    both = run_episodes([flat_world, other], APFController(), "mujoco")
    single = run_episode(other, APFController(), "mujoco")
    np.testing.assert_array_equal(both[1].robot_pos, single.robot_pos)
    assert both[1].reason == single.reason


def test_gfs_episodes_do_not_depend_on_their_batch(write_scenario, flat_doc, flat_world) -> None:  # noqa: E501
    """Bitwise: an episode run in a lockstep batch equals the same episode run alone.

    So training results do not depend on how a generation is split into batches (one per
    worker, or chunk sizes), and a controller evaluated alone behaves as it did in training.
    """
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [12.0, 12.0], "radius": 1.5, "height_m": 1.5},
        {"shape": "disc", "center": [14.0, 17.0], "radius": 1.0, "height_m": 1.5}]
    other = build_world(load_scenario(write_scenario(flat_doc)))
    genomes = initial_population(4, seed=2)
    worlds = [flat_world, other, other, flat_world]
    batch = run_episodes(worlds, GFSController(genomes), "mujoco")
    assert len({r.time_s for r in batch}) > 1  # the set of running episodes changes
    for e, world in enumerate(worlds):
        alone = run_episode(world, GFSController(genomes[e]), "mujoco")
        assert batch[e].reason == alone.reason
        for name in ("robot_pos", "commands", "box_quat", "obstacle_distance"):
            np.testing.assert_array_equal(getattr(batch[e], name), getattr(alone, name))


def test_collision(write_scenario, flat_doc) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "rect", "center": [15.0, 5.0], "size": [1.0, 8.0], "height_m": 2.0}]
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.tile([1.0, 0.0], (4, 1))), "mujoco")
    m = episode_metrics(result, world)
    assert m.reason == "collision" and m.collided and not m.success
    assert m.min_obstacle_distance_m <= 1.0
    assert m.min_obstacle_distance_m > 0.8  # it stopped at the threshold


def test_collision_rule_metrics_and_sensing_agree_with_an_exact_reference(write_scenario,
                                                                         flat_doc) -> None:
    """The recorded distance of every robot at every sample is the exact distance to the
    nearest point of an obstacle cell or of the map's edge (a loop over every cell of the map;
    the moves are short and straight at the obstacle, so a move's least distance is at its
    end), the episode ends at
    the first sample where one is within the threshold, and min d_o is the smallest of them."""
    flat_doc["terrain"]["features"] = [
        {"shape": "rect", "center": [15.0, 5.0], "size": [1.0, 8.0], "height_m": 2.0}]
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.tile([1.0, 0.0], (4, 1))), "kinematic")
    assert result.reason == "collision"
    tmap = world.tmap
    rows, cols = np.nonzero(~tmap.traversable)
    xy = result.robot_pos[..., :2]
    ex = np.maximum(np.abs(xy[..., 0, None] - cols * tmap.dx) - tmap.dx / 2, 0.0)
    ey = np.maximum(np.abs(xy[..., 1, None] - rows * tmap.dy) - tmap.dy / 2, 0.0)
    exact = np.hypot(ex, ey).min(axis=-1)  # (T, N)
    (x1, y1) = (np.array(tmap.traversable.shape[::-1]) - 1) * (tmap.dx, tmap.dy)
    edge = np.minimum.reduce([xy[..., 0], x1 - xy[..., 0], xy[..., 1], y1 - xy[..., 1]])
    exact = np.minimum(exact, edge)
    np.testing.assert_allclose(result.obstacle_distance, exact, rtol=0, atol=1e-12)
    thr = world.scenario.limits.collision_threshold_m
    assert (exact[-1] <= thr).any() and (exact[:-1] > thr).all()
    m = episode_metrics(result, world)
    assert m.min_obstacle_distance_m == pytest.approx(exact.min(), abs=1e-12)


def test_out_of_map(write_scenario, flat_doc) -> None:
    flat_doc["limits"]["collision_threshold_m"] = 0.0  # the edge itself then collides
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.tile([-3.0, 0.0], (4, 1))), "kinematic")
    assert result.reason == "out_of_map" and result.collided


def test_the_map_edge_is_an_obstacle(flat_world) -> None:
    """A robot nearer the map's edge than the collision threshold collides, as near a cell."""
    result = run_episode(flat_world, FixedCommands(np.tile([-1.0, 0.0], (4, 1))), "kinematic")
    assert result.reason == "collision" and result.collided
    x_min = result.robot_pos[:, :, 0].min(axis=1)
    assert x_min[-1] <= 1.0 < x_min[:-1].min()  # it ended at the first step within 1 m
    m = episode_metrics(result, flat_world)
    assert m.min_obstacle_distance_m == pytest.approx(x_min[-1], abs=1e-9)


def _one_cell_world(write_scenario, flat_doc):
    """The flat map at 0.25 m with one obstacle cell, centred at (7, 4), and threshold 0."""
    flat_doc["terrain"]["resolution_m"] = 0.25
    flat_doc["limits"]["collision_threshold_m"] = 0.0
    world = build_world(load_scenario(write_scenario(flat_doc)))
    mask = np.ones_like(world.tmap.traversable)
    mask[16, 28] = False  # row y = 4 m, column x = 7 m
    world.tmap = dataclasses.replace(world.tmap, traversable=mask)
    return world


def test_a_one_cell_obstacle_crossed_between_control_steps_is_caught(write_scenario,
                                                                      flat_doc) -> None:
    """At 4 m/s a robot moves 0.4 m a control step: the two robots on y = 4 m sample
    x = 6.8 and 7.2 m, on either side of the 0.25 m cell, and never stand on it."""
    world = _one_cell_world(write_scenario, flat_doc)
    result = run_episode(world, FixedCommands(np.tile([4.0, 0.0], (4, 1))), "kinematic")
    assert result.reason == "collision"
    on_row = result.robot_pos[-1, [2, 3], 0]  # the two robots at y = 4 m
    assert on_row.max() == pytest.approx(7.2, abs=1e-6)
    cols = np.rint(result.robot_pos[..., 0] / 0.25)
    rows = np.rint(result.robot_pos[..., 1] / 0.25)
    assert not ((cols == 28) & (rows == 16)).any()  # no sample stood on the cell
    assert result.obstacle_distance[-1].min() == 0.0  # the move since the last one crossed it


def test_swept_distance_is_the_least_distance_along_each_move() -> None:
    """Against a dense reference: the least exact distance at 2000 points of each move."""
    from testbed.episodes.runner import swept_distance
    from testbed.terrain.clearance import ClearanceField
    from testbed.terrain.traversability import TraversabilityMap

    rng = np.random.default_rng(3)
    mask = rng.random((40, 40)) > 0.03
    tmap = TraversabilityMap(np.zeros((40, 40)), mask, 0.5, 0.5, 3.0, 2)
    field = ClearanceField([tmap])
    a = rng.uniform(2, 17, (1, 64, 2))
    b = a + rng.uniform(-0.4, 0.4, (1, 64, 2))
    da, db = field.query(a)[1], field.query(b)[1]
    t = np.linspace(0, 1, 2000)[None, :, None]
    dense = field.query(a[0, :, None] + t * (b - a)[0, :, None], np.zeros(64, int))[1].min(1)
    got = swept_distance(field, a, b, da, db, np.array([0]), np.array([1.0]))[0]
    near = (da + db - np.hypot(*(b - a)[0].T)) / 2 <= 1.0
    assert near.sum() > 10 and (~near).sum() > 10  # both kinds of moves occur
    np.testing.assert_allclose(got[near[0]], dense[near[0]], atol=0.011)  # a 2 cm step
    assert (got <= db[0]).all() and (got[~near[0]] == db[0, ~near[0]]).all()
    assert (dense[~near[0]] > 1.0).all()  # a move the bound clears is clear


def test_timeout_and_step_cap(write_scenario, flat_doc) -> None:
    flat_doc["limits"]["max_time_s"] = 3.0
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.zeros((4, 2))), "mujoco")
    assert result.reason == "timeout"
    assert result.time_s == pytest.approx(3.0)
    assert len(result.t) == 31


def test_stall_rule(flat_world) -> None:
    result = run_episode(flat_world, FixedCommands(np.zeros((4, 2))), "kinematic",
                         stall=StallRule(window_s=5.0, distance_m=0.05))
    assert result.reason == "stalled" and result.time_s == pytest.approx(5.0)


def test_progress_rule_ends_a_team_that_moves_without_getting_closer(flat_world) -> None:
    team = flat_world.scenario.team
    way = team.target.mean(axis=0) - team.initial.mean(axis=0)
    side = np.array([-way[1], way[0]]) / np.linalg.norm(way) * 0.2  # 0.2 m/s across the way
    sideways = FixedCommands(np.tile(side, (4, 1)))
    plain = run_episode(flat_world, sideways, "kinematic", stall=StallRule(window_s=5.0))
    assert plain.time_s > 5.0  # it moves, so the displacement rule alone does not stop it
    rule = StallRule(window_s=5.0, progress_m=0.5)
    result = run_episode(flat_world, sideways, "kinematic", stall=rule)
    assert result.reason == "stalled" and result.time_s == pytest.approx(5.0)
    # a team that closes in exponentially (ever slower) is not cut off near its target
    def proportional(obs):
        return 0.3 * (obs.target - obs.position)

    near = StallRule(window_s=5.0, progress_m=2.0)
    assert run_episode(flat_world, proportional, "kinematic", stall=near).reason == "success"


def test_moving_targets(flat_world) -> None:
    """A target source (e.g. planner waypoints) replaces each robot's fixed target input."""
    goals = flat_world.scenario.team.target
    mid = (flat_world.scenario.team.initial + goals) / 2

    def waypoints(t, state):
        return (mid if t < 20 else goals)[None]

    result = run_episode(flat_world, APFController(), "kinematic", targets=waypoints)
    assert result.reason == "success"
    k = int(19.9 / 0.1)
    centre = result.robot_pos[k, :, :2].mean(axis=0)
    assert np.linalg.norm(centre - mid.mean(axis=0)) < 0.3


def test_path_length_analytic() -> None:
    pos = np.zeros((3, 1, 3))
    pos[1, 0, :2] = [3, 4]
    pos[2, 0, :2] = [3, 10]
    assert path_lengths(pos)[0] == pytest.approx(11.0)


def test_least_squares_velocity_analytic() -> None:
    r = np.array([[[-1, 1], [1, 1], [1, -1], [-1, -1]]], dtype=float)
    v0, w0 = np.array([0.3, -0.2]), 0.4
    rigid = v0 + w0 * np.stack([-r[0, :, 1], r[0, :, 0]], axis=1)
    v, w = rigid_body_velocity(r, rigid[None])
    np.testing.assert_allclose(v[0], v0)
    assert w[0] == pytest.approx(w0)
    # one robot pushing alone: the centre moves at a quarter, plus a rotation
    cmd = np.zeros((1, 4, 2))
    cmd[0, 0] = [4.0, 0.0]
    v, w = rigid_body_velocity(r, cmd)
    np.testing.assert_allclose(v[0], [1.0, 0.0])
    assert w[0] == pytest.approx(-(1 * 4.0) / 8.0)


def test_signed_angles() -> None:
    heading = np.array([0.0, np.pi / 2])
    vec = np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(relative_angle(heading, vec), [np.pi / 2, -np.pi / 2])


def test_kinematic_attitude_on_ramp(write_scenario, flat_doc, tmp_path) -> None:
    x = np.arange(61) * 0.5
    np.save(tmp_path / "ramp.npy", np.tile(np.tan(np.radians(2.0)) * x, (61, 1)))
    flat_doc["terrain"] = {"source": "file", "path": "ramp.npy", "resolution_m": 0.5}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.zeros((4, 2))), "kinematic",
                         stall=StallRule(window_s=1.0))
    roll, pitch, _ = np.degrees(result.rpy[-1])
    # the start layout has yaw -90 deg (robot 1 top-left ... ), so the slope shows as roll
    assert max(abs(roll), abs(pitch)) == pytest.approx(2.0, abs=1e-6)


def test_episode_dataclass_replace_keeps_reason(flat_world) -> None:
    r = run_episode(flat_world, FixedCommands(np.zeros((4, 2))), "kinematic",
                    stall=StallRule(window_s=1.0))
    assert dataclasses.replace(r, scenario="x").reason == "stalled"


def test_a_broken_simulation_ends_as_physics_at_its_last_valid_state(write_scenario,
                                                                     flat_doc) -> None:
    """A servo so stiff that MuJoCo throws the team kilometres in one control period: the
    episode ends as "physics", and its history and metrics stop at the last sound state."""
    flat_doc["robot"] = {"kv": 1e9, "max_force_n": 1e9, "max_speed_mps": 1000.0}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.tile([1.0, 0.5], (4, 1))), "mujoco")
    assert result.reason == "physics"
    start = world.scenario.team.initial
    assert np.abs(result.robot_pos[-1, :, :2] - start).max() < 1.0  # not kilometres away
    m = episode_metrics(result, world)
    assert m.path_length_total_m < 4.0


def test_attitude_of_a_zero_quaternion_is_nan() -> None:
    from testbed.sim.rotations import quat_to_rpy

    rpy = quat_to_rpy(np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0], [np.nan, 0, 0, 1]]))
    assert np.allclose(rpy[0], 0.0) and np.isnan(rpy[1:]).all()


def test_a_controller_that_halts_an_episode_ends_it_there(flat_world) -> None:
    """A controller's ``halted()`` ends those episodes at that control step as "halted" (that
    step's commands not applied); the batch's other episodes run on as they would alone."""

    class HaltsFirst:
        name = "halts"

        def __init__(self) -> None:
            self.apf, self.calls = APFController(), 0

        def __call__(self, obs):  # noqa: ANN001, ANN204
            self.calls += 1
            return self.apf(obs)

        def halted(self) -> list[int]:
            return [0] if self.calls >= 30 else []

    halted, other = run_episodes([flat_world, flat_world], HaltsFirst(), "kinematic")
    alone = run_episode(flat_world, APFController(), "kinematic")
    assert halted.reason == "halted" and halted.time_s == pytest.approx(2.9)
    np.testing.assert_array_equal(halted.robot_pos, alone.robot_pos[:30])
    np.testing.assert_array_equal(halted.commands[-1], 0.0)
    assert other.reason == alone.reason == "success"
    np.testing.assert_array_equal(other.robot_pos, alone.robot_pos)
