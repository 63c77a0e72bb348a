"""The MuJoCo transport world: compiles, steps without warnings, follows Eq. 5 on flat ground."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from testbed.control.apf import APFController
from testbed.episodes.runner import run_episode
from testbed.scenario.load import load_scenario
from testbed.sim.physics.kinematic import rigid_body_velocity
from testbed.sim.physics.mujoco import MujocoBackend
from testbed.sim.rotations import quat_to_rpy
from testbed.sim.world import build_world

from _support import SCENARIO_FILES, FixedCommands


def _flat_world(write_scenario, flat_doc, **robot):
    if robot:
        flat_doc["robot"] = robot
    return build_world(load_scenario(write_scenario(flat_doc)))


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_scenario_runs_10s_without_warnings(path: Path) -> None:
    sc = load_scenario(path)
    sc = dataclasses.replace(sc, limits=dataclasses.replace(sc.limits, max_time_s=10.0))
    world = build_world(sc)
    backend = MujocoBackend([world])
    backend.reset()
    for _ in range(100):
        state = backend.step(np.full((1, world.n_robots, 2), 0.5), np.ones(1, dtype=bool))
    assert not state.failed.any()
    assert not backend.datas[0].warning.number.any()
    result = run_episode(world, APFController(), "mujoco")
    assert result.reason != "physics"
    assert not any(d.warning.number.any() for d in [backend.datas[0]])


def test_named_elements(write_scenario, flat_doc) -> None:
    world = _flat_world(write_scenario, flat_doc)
    m = world.model
    for i in range(4):
        assert m.site(f"robot{i}_actuation").id >= 0
        assert m.body(f"robot{i}_base").parentid[0] == m.body("box").id
        assert m.actuator(f"robot{i}_vx").trntype == mujoco.mjtTrn.mjTRN_SITE
    assert m.key("home").id == 0
    assert m.hfield("terrain").nrow[0] == 61


def test_equal_commands_move_box_at_commanded_velocity(write_scenario, flat_doc) -> None:
    world = _flat_world(write_scenario, flat_doc)
    cmd = np.array([0.8, -0.3])
    backend = MujocoBackend([world])
    backend.reset()
    for _ in range(20):
        backend.step(np.broadcast_to(cmd, (1, 4, 2)).copy(), np.ones(1, dtype=bool))
    d = backend.datas[0]
    vel = d.qvel[:2]
    np.testing.assert_allclose(vel, cmd, atol=1e-3)
    assert abs(d.qvel[5]) < 1e-3
    rpy = quat_to_rpy(d.qpos[3:7])
    assert np.all(np.abs(np.degrees(rpy[:2])) < 0.05)


def test_unequal_commands_give_least_squares_velocity(write_scenario, flat_doc) -> None:
    """Eq. 5: the box moves with the least-squares rigid-body solution of the commands."""
    world = _flat_world(write_scenario, flat_doc)
    rng = np.random.default_rng(1)
    cmds = rng.uniform(-0.5, 0.5, size=(1, 4, 2))
    backend = MujocoBackend([world])
    state = backend.reset()
    for _ in range(5):  # 0.5 s: about 15 actuator time constants
        state = backend.step(cmds, np.ones(1, dtype=bool))
    d = backend.datas[0]
    r = state.robot_pos[:, :, :2] - state.box_pos[:, None, :2]
    v_ls, w_ls = rigid_body_velocity(r, cmds)
    np.testing.assert_allclose(d.qvel[:2], v_ls[0], atol=5e-3)
    assert d.qvel[5] == pytest.approx(w_ls[0], abs=5e-3)
    # and the commands really are not a rigid motion
    resid = cmds[0] - (v_ls[0] + w_ls[0] * np.stack([-r[0, :, 1], r[0, :, 0]], axis=1))
    assert np.abs(resid).max() > 0.1


def test_robot_state_read_from_bodies(write_scenario, flat_doc) -> None:
    world = _flat_world(write_scenario, flat_doc)
    backend = MujocoBackend([world])
    backend.reset()
    cmds = np.array([[[0.3, 0.1], [0.2, 0.4], [-0.1, 0.2], [0.0, 0.0]]])
    for _ in range(7):
        state = backend.step(cmds, np.ones(1, dtype=bool))
    m, d = world.model, backend.datas[0]
    mujoco.mj_forward(m, d)
    for i in range(4):
        np.testing.assert_allclose(state.robot_pos[0, i], d.body(f"robot{i}_base").xpos,
                                   atol=1e-9)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(f"robot{i}_base").id,
                                 vel, 0)
        np.testing.assert_allclose(state.robot_vel[0, i], vel[3:5], atol=1e-9)


def test_roll_pitch_read_from_tilted_body(write_scenario, flat_doc, tmp_path) -> None:
    """On a plane tilted 2 deg about y, the simulated box pitches by 2 deg."""
    ny, nx, d = 61, 61, 0.5
    x = np.arange(nx) * d
    z = np.tile(math.tan(math.radians(2.0)) * x, (ny, 1))
    np.save(tmp_path / "ramp.npy", z)
    flat_doc["terrain"] = {"source": "file", "path": "ramp.npy", "resolution_m": 0.5}
    flat_doc["team"]["initial"] = [[14, 16], [16, 16], [16, 14], [14, 14]]  # yaw 0
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, FixedCommands(np.zeros((4, 2))), "mujoco")
    roll, pitch, _ = np.degrees(result.rpy[-1])
    # box x axis points up the slope: positive rotation about y tilts x down, so pitch = -2
    assert pitch == pytest.approx(-2.0, abs=0.05)
    assert roll == pytest.approx(0.0, abs=0.05)


def test_physics_failure_ends_episode(write_scenario, flat_doc, monkeypatch) -> None:
    world = _flat_world(write_scenario, flat_doc)
    original = MujocoBackend.step

    def broken_step(self, commands, active):
        self.datas[0].qvel[:] = 1e30  # blow the simulation up
        return original(self, commands, active)

    monkeypatch.setattr(MujocoBackend, "step", broken_step)
    result = run_episode(world, APFController(), "mujoco")
    assert result.reason == "physics"


def test_scene_xml_round_trip(write_scenario, flat_doc, tmp_path) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [12.0, 20.0], "radius": 2.0, "height_m": 1.5}]
    world = _flat_world(write_scenario, flat_doc)
    path = world.to_xml(tmp_path / "scene")
    loaded = mujoco.MjModel.from_xml_path(str(path))
    np.testing.assert_allclose(loaded.hfield_data, world.model.hfield_data, atol=1e-6)
    assert loaded.nu == world.model.nu
    assert loaded.body("box").id == world.model.body("box").id


def test_scene_xml_opens_at_the_start_pose(write_scenario, flat_doc, tmp_path) -> None:
    """`python -m mujoco.viewer --mjcf=scene.xml` shows the team at its start, resting on the
    terrain, not at the map corner: the bodies hold the start pose (the keyframe too)."""
    flat_doc["terrain"]["base"] = {"kind": "fbm", "seed": 3, "hurst": 0.8, "relief_m": 0.3}
    flat_doc["team"] = {"initial": [[9.0, 11.0], [11.0, 11.0], [11.0, 9.0], [9.0, 9.0]],
                        "target": [[21, 21], [21, 19], [19, 19], [19, 21]]}
    world = _flat_world(write_scenario, flat_doc)
    model = mujoco.MjModel.from_xml_path(str(world.to_xml(tmp_path / "scene")))
    data = mujoco.MjData(model)  # qpos0: what a viewer shows first
    mujoco.mj_forward(model, data)
    box = model.joint("box_joint").qposadr[0]
    np.testing.assert_allclose(data.qpos[box:box + 7], world.spawn_qpos(), atol=1e-5)
    np.testing.assert_allclose(model.key("home").qpos[box:box + 7], world.spawn_qpos(), atol=1e-5)
    feet = np.array([data.xpos[model.body(f"robot{i}_base").id] for i in range(4)])
    np.testing.assert_allclose(feet[:, :2], world.start_positions(), atol=1e-4)
    ground = world.elevation.height_at(feet[:, :2])
    gap = feet[:, 2] - world.scenario.robot.radius_m - ground
    assert (gap > -0.01).all() and (gap < 0.3).all()  # on the ground (level, over 0.3 m of relief)


def test_other_team_sizes(write_scenario, flat_doc) -> None:
    """Nothing assumes four robots: three robots on three corners of a 3 x 2 m box."""
    flat_doc["object"] = {"size_m": [3.0, 2.0, 0.3], "mass_kg": 15.0}
    flat_doc["team"] = {"initial": [[3.5, 6], [6.5, 6], [6.5, 4]],
                        "target": [[18.5, 21], [21.5, 21], [21.5, 19]]}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    assert world.model.nu == 6
    result = run_episode(world, APFController(), "mujoco")
    assert result.reason == "success"


@pytest.mark.parametrize(("key", "where", "what"), [
    ("initial", [[0.5, 6.0], [2.5, 6.0], [2.5, 4.0], [0.5, 4.0]], "the map's edge"),
    ("target", [[21, 21], [21, 19], [19, 19], [19, 21]], "an obstacle")])
def test_a_start_or_target_within_the_threshold_of_the_region_is_refused(
        write_scenario, flat_doc, key: str, where: list, what: str) -> None:
    """The map's edge counts as an obstacle for the collision rule, so a start 0.5 m from it
    is refused as one 0.5 m from a cell is."""
    from testbed.errors import ScenarioError

    if key == "initial":
        flat_doc["team"]["initial"] = where
        flat_doc["team"]["target"] = [[x + 15, y] for x, y in where]
    else:
        flat_doc["terrain"]["features"] = [
            {"shape": "rect", "center": [24.0, 20.0], "size": [1.0, 4.0], "height_m": 2.0}]
    with pytest.raises(ScenarioError, match=f"{key}.*from {what}, within the collision"):
        build_world(load_scenario(write_scenario(flat_doc)))
