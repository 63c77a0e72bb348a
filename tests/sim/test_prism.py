"""A prism on a convex polygon as the carried object: its footprint, its body, its team."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.control.files import load_controller, reactive_controller_path
from testbed.episodes.runner import run_episode
from testbed.errors import ScenarioError
from testbed.scenario.generate import TeamShape, generate, map_spec
from testbed.scenario.load import load_scenario
from testbed.sim.layout import Pose2D, build_layout
from testbed.sim.world import build_world

from _support import FixedCommands

# an irregular convex pentagon (no symmetry, so each robot has one vertex)
PENTAGON = np.array([[r * math.cos(a), r * math.sin(a)] for r, a in
                     zip((1.5, 1.3, 1.6, 1.2, 1.4), np.arange(5) * 2 * math.pi / 5, strict=True)])
START, GOAL = Pose2D(6.0, 6.0, 0.2), Pose2D(22.0, 21.0, -0.9)


def _doc(flat_doc, verts: np.ndarray, robots: np.ndarray | None = None, **extra):  # noqa: ANN001, ANN003, ANN202
    robots = verts if robots is None else robots
    flat_doc["object"] = {"vertices": verts.tolist(), "height_m": 0.3, **extra}
    flat_doc["team"] = {"initial": START.apply(robots).tolist(),
                        "target": GOAL.apply(robots).tolist()}
    return flat_doc


def test_robots_on_a_prisms_vertices_in_any_order(write_scenario, flat_doc) -> None:
    """Five robots listed in another order, the footprint given clockwise: each robot finds
    its vertex, and the poses are the ones they were placed at."""
    robots = PENTAGON[[2, 0, 4, 1, 3]]
    sc = load_scenario(write_scenario(_doc(flat_doc, PENTAGON[::-1].copy(), robots)))
    assert len(sc.object.vertices) == 5
    extent = PENTAGON.max(axis=0) - PENTAGON.min(axis=0)
    assert sc.object.size_m == pytest.approx((*extent, 0.3))
    lay = build_layout(sc)
    np.testing.assert_allclose(lay.offsets, robots, atol=1e-12)
    assert (lay.start.x, lay.start.y) == pytest.approx((START.x, START.y), abs=1e-9)
    assert math.remainder(lay.goal.yaw - GOAL.yaw, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_a_prism_on_a_boxs_footprint_is_that_box(write_scenario, flat_doc) -> None:
    """The same mass and inertia in MuJoCo, and the same motion under the same commands."""
    corners = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])
    box = build_world(load_scenario(write_scenario(
        {**flat_doc, "object": {"size_m": [2.0, 2.0, 0.3]}}, "box.toml")))
    doc = _doc(flat_doc, corners)
    doc["team"] = {k: getattr(box.scenario.team, k).tolist() for k in ("initial", "target")}
    prism = build_world(load_scenario(write_scenario(doc, "prism.toml")))
    a, b = box.model.body("box"), prism.model.body("box")
    assert prism.model.geom("box_geom").type[0] == 7  # mjGEOM_MESH
    assert b.mass[0] == pytest.approx(a.mass[0], rel=1e-12)
    np.testing.assert_allclose(np.sort(b.inertia), np.sort(a.inertia), rtol=1e-7)  # float32 mesh
    np.testing.assert_allclose(b.ipos, a.ipos, atol=1e-9)
    drive = FixedCommands(np.array([0.6, 0.3]))
    runs = [run_episode(w, drive, "mujoco") for w in (box, prism)]
    n = min(len(r.t) for r in runs)
    np.testing.assert_allclose(runs[1].robot_pos[:n], runs[0].robot_pos[:n], atol=1e-6)


def test_a_trained_controller_carries_a_pentagon(write_scenario, flat_doc) -> None:
    """Each robot decides from its own inputs, so the four-robot GFS drives five unchanged."""
    world = build_world(load_scenario(write_scenario(_doc(flat_doc, PENTAGON))))
    ctrl, _ = load_controller(reactive_controller_path())
    result = run_episode(world, ctrl, "mujoco")
    assert result.reason == "success"
    np.testing.assert_allclose(result.robot_pos[-1, :, :2], world.goal_positions(), atol=0.25)


def test_generated_maps_take_a_prism_team(write_scenario, flat_doc) -> None:
    world = build_world(load_scenario(write_scenario(_doc(flat_doc, PENTAGON))))
    made = generate(5, map_spec(5, size_m=40.0, team=TeamShape.of(world))).world
    assert made.scenario.object.vertices == world.scenario.object.vertices
    np.testing.assert_allclose(made.layout.offsets, world.layout.offsets, atol=1e-9)


@pytest.mark.parametrize(("obj", "fragment"), [
    ({"vertices": [[0, 0], [1, 0]]}, "at least 3 vertices"),
    ({"vertices": [[0, 0], [2, 0], [0.5, 0.5], [0, 2]]}, "convex polygon"),  # a dart
    ({"vertices": [[0, 0], [1, 0], [2, 0], [1, 1]]}, "convex polygon"),  # a straight corner
    ({"vertices": (PENTAGON[[0, 2, 4, 1, 3]]).tolist()}, "convex polygon"),  # a pentagram
    ({"vertices": [[0, 0], [0, 0], [1, 1]]}, "coincide"),
    ({"vertices": PENTAGON.tolist(), "size_m": [2, 2, 0.3]}, "not both"),
    ({"size_m": [2, 2, 0.3], "height_m": 0.3}, "height_m is a prism's"),
])
def test_a_bad_prism_is_named(write_scenario, flat_doc, obj: dict, fragment: str) -> None:  # noqa: ANN001
    flat_doc["object"] = obj
    with pytest.raises(ScenarioError, match=fragment):
        load_scenario(write_scenario(flat_doc))


def test_attach_points_must_lie_on_the_prism(write_scenario, flat_doc) -> None:
    inside = np.array([[0.0, 0.0], [1.0, 0.2], [-0.5, 0.9]])
    doc = _doc(flat_doc, PENTAGON, inside)
    doc["team"]["attach"] = inside.tolist()
    np.testing.assert_array_equal(build_layout(load_scenario(write_scenario(doc))).offsets,
                                  inside)
    outside = inside.copy()
    outside[1] = [1.4, 0.9]  # inside the bounding box, outside the pentagon
    doc = _doc(flat_doc, PENTAGON, outside)
    doc["team"]["attach"] = outside.tolist()
    with pytest.raises(ScenarioError, match="off the 5-vertex prism object's footprint"):
        build_layout(load_scenario(write_scenario(doc)))
