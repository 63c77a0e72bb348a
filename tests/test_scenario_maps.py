"""The paper scenarios' maps are what they claim: non-trivial, yet solvable with clearance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from testbed.reachability import check_scenario_map
from testbed.scenario import load_scenario
from testbed.world import build_world

from conftest import SCENARIO_DIR


def _world(name: str):  # noqa: ANN202
    return build_world(load_scenario(SCENARIO_DIR / f"{name}.toml"))


@pytest.mark.parametrize("name", ["train-1", "train-2", "test-1", "test-2", "test-3"])
def test_blocked_but_solvable(name: str) -> None:
    world = _world(name)
    chk = check_scenario_map(world)
    thr = world.scenario.limits.collision_threshold_m
    assert chk.straight_line_blocked(thr), "driving straight would be collision-free"
    assert chk.corridor_exists, "no corridor with 1 m clearance for every robot"
    assert chk.start_clearance_m > thr + 0.5
    assert chk.goal_clearance_m > thr + 0.5


def test_train_1_local_minimum_and_obstacle_near_target() -> None:
    """An obstacle straddles the straight line: it reaches 3 m or more to either side."""
    world = _world("train-1")
    sc = world.scenario
    a, b = sc.team.initial.mean(axis=0), sc.team.target.mean(axis=0)
    u = (b - a) / np.linalg.norm(b - a)
    labels, _ = ndimage.label(world.tmap.obstacles, structure=np.ones((3, 3)))
    rows, cols = np.nonzero(world.tmap.obstacles)
    rel = np.stack([cols * world.tmap.dx, rows * world.tmap.dy], axis=1) - a
    along, across = rel @ u, rel @ np.array([-u[1], u[0]])
    on_line = (np.abs(across) < 0.5) & (along > 0) & (along < np.linalg.norm(b - a))
    assert on_line.any()
    blocking = labels[rows[on_line], cols[on_line]][0]
    mine = labels[rows, cols] == blocking
    assert across[mine].min() < -3.0 and across[mine].max() > 3.0
    chk = check_scenario_map(world)
    assert chk.goal_clearance_m < 5.0  # an obstacle sits close to the target


def test_train_2_is_cluttered() -> None:
    world = _world("train-2")
    labels, n = ndimage.label(world.tmap.obstacles, structure=np.ones((3, 3)))
    assert n >= 6
    sc = world.scenario
    a, b = sc.team.initial.mean(axis=0), sc.team.target.mean(axis=0)
    pts = a + np.linspace(0, 1, 400)[:, None] * (b - a)
    rows, cols = np.nonzero(world.tmap.obstacles)
    cells = np.stack([cols * world.tmap.dx, rows * world.tmap.dy], axis=1)
    near = set()
    for p in pts:
        d = np.hypot(*(cells - p).T)
        near |= set(labels[rows[d < 4.0], cols[d < 4.0]].tolist())
    assert len(near) >= 3  # several obstacles across the way


def test_test_scenarios_share_one_fbm_map() -> None:
    maps = [_world(n).elevation.elevation for n in ("test-1", "test-2", "test-3")]
    assert maps[0].shape == (201, 201)
    assert np.array_equal(maps[0], maps[1]) and np.array_equal(maps[0], maps[2])
    frac = float(_world("test-1").tmap.obstacles.mean())
    assert 0.05 < frac < 0.4
