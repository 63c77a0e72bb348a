"""Robots attached anywhere on the object's footprint ([team].attach), any number of them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.control.files import load_controller
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.errors import ScenarioError
from testbed.scenario.load import load_scenario
from testbed.sim.layout import Pose2D, build_layout
from testbed.sim.world import build_world

from _support import SCENARIO_DIR

# eight robots on a 4 x 2 m box: its vertices and edge midpoints
EIGHT = np.array([[-2, 1], [0, 1], [2, 1], [2, 0], [2, -1], [0, -1], [-2, -1], [-2, 0]], float)


def _doc(flat_doc, attach: np.ndarray, start: Pose2D, goal: Pose2D, size=(4.0, 2.0)):  # noqa: ANN001, ANN202
    flat_doc["object"] = {"size_m": [*size, 0.3]}
    flat_doc["team"] = {"initial": start.apply(attach).tolist(),
                        "target": goal.apply(attach).tolist(), "attach": attach.tolist()}
    return flat_doc


def test_attach_points_give_the_offsets_and_the_poses(write_scenario, flat_doc) -> None:
    start, goal = Pose2D(6.0, 6.0, 0.3), Pose2D(22.0, 21.0, -1.2)
    sc = load_scenario(write_scenario(_doc(flat_doc, EIGHT, start, goal)))
    lay = build_layout(sc)
    np.testing.assert_array_equal(lay.offsets, EIGHT)
    for got, want in ((lay.start, start), (lay.goal, goal)):
        assert (got.x, got.y) == pytest.approx((want.x, want.y), abs=1e-9)
        assert math.remainder(got.yaw - want.yaw, 2 * math.pi) == pytest.approx(0, abs=1e-9)
    # interior points count too: three robots, one at the centre
    inner = np.array([[0.0, 0.0], [1.5, 0.5], [-1.0, -0.8]])
    lay = build_layout(load_scenario(write_scenario(_doc(flat_doc, inner, start, goal))))
    np.testing.assert_array_equal(lay.offsets, inner)


@pytest.mark.parametrize(("attach", "moved", "fragment"), [
    (np.array([[-2, 1], [0, 1.2], [2, 1], [2, -1]]), None, "off the 4x2 m object's footprint"),
    (np.array([[-2, 1], [-2, 1], [2, 1], [2, -1]]), None, "same point"),
    (np.array([[-2, 1], [0, 1], [2, 1]]), None, "one line"),
    (np.array([[-2, 1], [0, 1], [2, 1], [2, -1]]), "initial", "not at their attach points"),
    (np.array([[-2, 1], [0, 1], [2, 1], [2, -1]]), "target", "targets are not the attach"),
])
def test_bad_attach_points_are_named(write_scenario, flat_doc, attach: np.ndarray,  # noqa: ANN001
                                     moved: str | None, fragment: str) -> None:
    doc = _doc(flat_doc, attach, Pose2D(6.0, 6.0, 0.0), Pose2D(22.0, 21.0, 0.0))
    if moved is not None:
        doc["team"][moved][0] = [doc["team"][moved][0][0] + 0.1, doc["team"][moved][0][1]]
    with pytest.raises(ScenarioError, match=fragment):
        build_layout(load_scenario(write_scenario(doc)))


def test_attach_must_list_every_robot(write_scenario, flat_doc) -> None:
    doc = _doc(flat_doc, EIGHT, Pose2D(6.0, 6.0, 0.0), Pose2D(22.0, 21.0, 0.0))
    doc["team"]["attach"] = doc["team"]["attach"][:7]
    with pytest.raises(ScenarioError, match="attach has 7 points"):
        load_scenario(write_scenario(doc))


def test_a_four_robot_controller_drives_eight_unchanged(write_scenario, flat_doc) -> None:
    """The shipped guided GFS, trained with four robots, takes eight on a 4 x 2 m box across
    a flat map, turning it by 90 deg, in MuJoCo."""
    doc = _doc(flat_doc, EIGHT, Pose2D(6.0, 6.0, 0.0), Pose2D(22.0, 21.0, math.pi / 2))
    world = build_world(load_scenario(write_scenario(doc)))
    assert world.n_robots == 8 and world.model.nu == 16
    m = episode_metrics(run_episode(world, load_controller(None)[0], "mujoco"), world)
    assert m.success and not m.collided, m.end_note()


def test_the_eight_robot_example_builds() -> None:
    world = build_world(load_scenario(SCENARIO_DIR / "eight-robots.toml"))
    assert world.n_robots == 8 and world.scenario.object.size_m[:2] == (4.0, 2.0)
    np.testing.assert_array_equal(world.layout.offsets, EIGHT)
